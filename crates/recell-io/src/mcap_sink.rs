//! Where a [`crate::recording::Recorder`]'s records go: straight into an
//! MCAP writer on the caller's thread, or through a queue to a writer
//! thread that owns the file.
//!
//! A recording file is written by the thread, so the control loop that
//! records every tick never waits on lz4 compressing a chunk (about 0.5 ms a
//! MiB) or on the disk (a stalled write, a slow card). The queue is
//! unbounded: the cell records a few tens of kilobytes a second before
//! compression, so even a disk stalled for an hour holds a hundred
//! megabytes in memory, and nothing is dropped. The thread applies the
//! records in the order they were queued, so the file is byte for byte the
//! one the caller's thread would have written.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Seek, Write};
use std::sync::mpsc::{Receiver, Sender, channel};
use std::thread::JoinHandle;

use mcap::McapError;
use mcap::records::MessageHeader;

use crate::recording::RecordingError;

/// One record for the writer thread.
enum Op {
    Schema { name: String, encoding: String, data: Vec<u8> },
    Channel { schema_id: u16, topic: String, encoding: String, metadata: BTreeMap<String, String> },
    Message { header: MessageHeader, data: Vec<u8> },
    Finish,
}

/// The caller's end of a writer thread.
pub(crate) struct Background {
    ops: Sender<Op>,
    /// The ids the thread gave a schema or channel.
    ids: Receiver<u16>,
    thread: Option<JoinHandle<Result<(), McapError>>>,
    /// The file, for errors.
    path: String,
}

/// An MCAP writer, here or on its own thread.
pub(crate) enum Sink<W: Write + Seek> {
    /// The caller's thread compresses and writes.
    Direct(Box<mcap::Writer<W>>),
    /// A writer thread does.
    Background(Background),
}

/// How the writer thread of `background` ended: its first failure (naming
/// the file) or a panic. Waits for it to end.
fn ended(background: &mut Background) -> Result<(), RecordingError> {
    let source = match background.thread.take().map(JoinHandle::join) {
        Some(Ok(Ok(()))) => return Ok(()),
        Some(Ok(Err(McapError::Io(e)))) => e,
        Some(Ok(Err(e))) => return Err(RecordingError::Mcap(e)),
        Some(Err(_)) => std::io::Error::other("the recording's writer thread panicked"),
        None => std::io::Error::other("the recording's writer thread has stopped"),
    };
    Err(RecordingError::Io { path: background.path.clone(), source })
}

/// The error of a writer thread that stopped before it was asked to.
fn stopped(background: &mut Background) -> RecordingError {
    ended(background).err().unwrap_or_else(|| RecordingError::Io {
        path: background.path.clone(),
        source: std::io::Error::other("the recording's writer thread has stopped"),
    })
}

impl Background {
    /// Starts the thread that owns `writer`, the MCAP writer of the file
    /// `path`.
    pub(crate) fn spawn(mut writer: mcap::Writer<BufWriter<File>>, path: String) -> Result<Self, std::io::Error> {
        let (ops, queue) = channel::<Op>();
        let (reply, ids) = channel::<u16>();
        let thread = std::thread::Builder::new().name("recording".into()).spawn(move || {
            while let Ok(op) = queue.recv() {
                match op {
                    Op::Schema { name, encoding, data } => {
                        let id = writer.add_schema(&name, &encoding, &data)?;
                        let _ = reply.send(id);
                    }
                    Op::Channel { schema_id, topic, encoding, metadata } => {
                        let id = writer.add_channel(schema_id, &topic, &encoding, &metadata)?;
                        let _ = reply.send(id);
                    }
                    Op::Message { header, data } => writer.write_to_known_channel(&header, &data)?,
                    Op::Finish => break,
                }
            }
            writer.finish()?;
            Ok(())
        })?;
        Ok(Self { ops, ids, thread: Some(thread), path })
    }

    /// Queues `op` and, for a schema or a channel, waits for its id.
    fn send(&mut self, op: Op, wants_id: bool) -> Result<u16, RecordingError> {
        if self.ops.send(op).is_err() {
            return Err(stopped(self));
        }
        if !wants_id {
            return Ok(0);
        }
        match self.ids.recv() {
            Ok(id) => Ok(id),
            Err(_) => Err(stopped(self)),
        }
    }
}

impl Drop for Background {
    /// A recorder dropped without [`Sink::finish`] (an error on the way)
    /// still leaves a finished file, as the MCAP writer does on its own.
    fn drop(&mut self) {
        if self.thread.is_some() {
            let _ = self.ops.send(Op::Finish);
            let _ = ended(self);
        }
    }
}

impl<W: Write + Seek> Sink<W> {
    /// Adds a schema; its id.
    pub(crate) fn add_schema(&mut self, name: &str, encoding: &str, data: &[u8]) -> Result<u16, RecordingError> {
        match self {
            Sink::Direct(w) => Ok(w.add_schema(name, encoding, data)?),
            Sink::Background(b) => {
                b.send(Op::Schema { name: name.into(), encoding: encoding.into(), data: data.to_vec() }, true)
            }
        }
    }

    /// Adds a channel; its id.
    pub(crate) fn add_channel(
        &mut self,
        schema_id: u16,
        topic: &str,
        encoding: &str,
        metadata: &BTreeMap<String, String>,
    ) -> Result<u16, RecordingError> {
        match self {
            Sink::Direct(w) => Ok(w.add_channel(schema_id, topic, encoding, metadata)?),
            Sink::Background(b) => b.send(
                Op::Channel { schema_id, topic: topic.into(), encoding: encoding.into(), metadata: metadata.clone() },
                true,
            ),
        }
    }

    /// Writes a message on a channel added before. On a writer thread an
    /// error shows on a later call or at [`Sink::finish`].
    pub(crate) fn write(&mut self, header: &MessageHeader, data: &[u8]) -> Result<(), RecordingError> {
        match self {
            Sink::Direct(w) => Ok(w.write_to_known_channel(header, data)?),
            Sink::Background(b) => b.send(Op::Message { header: *header, data: data.to_vec() }, false).map(|_| ()),
        }
    }

    /// Writes the summary and footer; for a writer thread, after every
    /// queued record, and waits for it.
    pub(crate) fn finish(self) -> Result<(), RecordingError> {
        match self {
            Sink::Direct(mut w) => Ok(w.finish().map(|_| ())?),
            Sink::Background(mut b) => {
                let _ = b.ops.send(Op::Finish);
                ended(&mut b)
            }
        }
    }
}
