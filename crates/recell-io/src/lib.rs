//! Outputs of recell for people: SVG plots.
#![warn(missing_docs)]

pub mod plot;
