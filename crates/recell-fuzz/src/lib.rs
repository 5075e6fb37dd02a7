//! Fuzzing of every recell file parser, in-process on stable Rust.
//!
//! Each [`targets::Target`] is a library parser (the one the CLI calls) with
//! seeds; [`fuzz`] makes cases from the seeds with the structure-aware
//! mutators of [`mutate`], runs each one under `catch_unwind`, times it, and
//! reports the cases, the crashes (panics, with the input that caused them)
//! and the slowest case. Out-of-memory aborts cannot be caught in-process:
//! they end the run, which is itself the finding.
#![warn(missing_docs)]

pub mod mutate;
pub mod targets;

use std::cell::RefCell;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::Once;
use std::time::{Duration, Instant};

use rand::{Rng, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

pub use targets::{Target, all};

/// A case that panicked.
#[derive(Debug, Clone)]
pub struct Crash {
    /// The input.
    pub input: Vec<u8>,
    /// The panic's message and location.
    pub message: String,
}

/// What a run of one target found.
#[derive(Debug, Clone, Default)]
pub struct Report {
    /// The target.
    pub target: String,
    /// Cases run.
    pub cases: u64,
    /// Cases the parser accepted (the rest it refused with an error).
    pub accepted: u64,
    /// Cases that panicked (at most the first 16 are kept with their input).
    pub crash_count: u64,
    /// The first crashes.
    pub crashes: Vec<Crash>,
    /// Cases that took longer than the per-case limit.
    pub over_limit: u64,
    /// The slowest case's time.
    pub slowest: Duration,
    /// The slowest case's size, bytes.
    pub slowest_len: usize,
    /// The slowest case's input.
    pub slowest_input: Vec<u8>,
    /// Time of the whole run.
    pub elapsed: Duration,
}

thread_local! {
    static LAST_PANIC: RefCell<Option<String>> = const { RefCell::new(None) };
}

/// Replaces the panic hook once with one that records the message for the
/// thread instead of printing it.
fn quiet_panics() {
    static HOOK: Once = Once::new();
    HOOK.call_once(|| {
        std::panic::set_hook(Box::new(|info| {
            let at = info.location().map(|l| format!(" at {}:{}", l.file(), l.line())).unwrap_or_default();
            let msg = info
                .payload()
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| info.payload().downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "panic".into());
            LAST_PANIC.with(|p| *p.borrow_mut() = Some(format!("{msg}{at}")));
        }));
    });
}

/// Runs `input` through the target once: whether it was accepted, or
/// `Err(message)` if it panicked.
pub fn run_one(target: &Target, input: &[u8]) -> Result<bool, String> {
    quiet_panics();
    catch_unwind(AssertUnwindSafe(|| (target.run)(input)))
        .map_err(|_| LAST_PANIC.with(|p| p.borrow_mut().take()).unwrap_or_else(|| "panic".into()))
}

/// How long and how hard to fuzz one target.
#[derive(Debug, Clone, Copy)]
pub struct Budget {
    /// Stop after this many cases.
    pub cases: u64,
    /// Or after this much time, whichever comes first.
    pub time: Option<Duration>,
    /// A case slower than this counts in [`Report::over_limit`].
    pub per_case_limit: Duration,
    /// Seed of the case stream (the same seed gives the same cases).
    pub seed: u64,
}

/// Fuzzes one target: the seeds themselves first, then mutated cases.
pub fn fuzz(target: &Target, budget: &Budget) -> Report {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(budget.seed);
    let mut report = Report { target: target.name.to_string(), ..Report::default() };
    let start = Instant::now();
    let mut k = 0u64;
    // One buffer for every case: no allocation per case in the harness itself.
    let mut input = Vec::with_capacity(mutate::MAX_LEN);
    while k < budget.cases {
        if k.is_multiple_of(64) && budget.time.is_some_and(|t| start.elapsed() >= t) {
            break;
        }
        match target.seeds.get(k as usize) {
            Some(seed) => {
                input.clear();
                input.extend_from_slice(seed);
            }
            None => {
                let seed = &target.seeds[rng.random_range(0..target.seeds.len())];
                mutate::mutate_into(&mut rng, seed, target.format, &mut input);
            }
        }
        let t0 = Instant::now();
        let outcome = run_one(target, &input);
        let took = t0.elapsed();
        if took > report.slowest {
            report.slowest = took;
            report.slowest_len = input.len();
            report.slowest_input.clone_from(&input);
        }
        if took > budget.per_case_limit {
            report.over_limit += 1;
        }
        match outcome {
            Ok(accepted) => report.accepted += u64::from(accepted),
            Err(message) => {
                report.crash_count += 1;
                if report.crashes.len() < 16 {
                    report.crashes.push(Crash { input: input.clone(), message });
                }
            }
        }
        k += 1;
    }
    report.cases = k;
    report.elapsed = start.elapsed();
    report
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_panicking_parser_is_caught_and_reported_with_its_input() {
        let t = Target {
            name: "panics-on-x",
            format: mutate::Format::Csv,
            seeds: vec![b"a,b\n1,2\n".to_vec()],
            run: |b| {
                assert!(!b.contains(&b'x'), "found an x");
                b.contains(&b',')
            },
        };
        assert_eq!(run_one(&t, b"a,bc"), Ok(true));
        assert_eq!(run_one(&t, b"abc"), Ok(false));
        let e = run_one(&t, b"xyz").unwrap_err();
        assert!(e.contains("found an x") && e.contains("lib.rs"), "{e}");
        let budget = Budget { cases: 3000, time: None, per_case_limit: Duration::from_secs(5), seed: 3 };
        let r = fuzz(&t, &budget);
        assert_eq!(r.cases, 3000);
        // The mutators insert quoted strings of x's: some cases must hit it.
        assert!(r.crash_count > 0 && r.crashes.iter().all(|c| c.input.contains(&b'x')));
    }

    #[test]
    fn every_seed_is_accepted_so_that_mutations_start_from_valid_input() {
        for t in all() {
            assert!(!t.seeds.is_empty(), "{}", t.name);
            for (k, s) in t.seeds.iter().enumerate() {
                let ok = run_one(&t, s).unwrap_or_else(|e| panic!("{}: seed {k} panics: {e}", t.name));
                assert!(ok, "{}: seed {k} is refused", t.name);
            }
        }
    }
}
