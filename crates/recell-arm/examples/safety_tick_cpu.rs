//! The safety tick's cost in on-CPU time (Linux: `/proc/thread-self/schedstat`),
//! next to wall time. On a shared, loaded machine criterion's wall-clock
//! figure includes the time the thread waits for a core; the CPU time does
//! not. Run with `cargo run --release -p recell-arm --example safety_tick_cpu`.

#[path = "../tests/common/mod.rs"]
#[allow(dead_code)]
mod common;

/// Nanoseconds this thread has spent on a CPU.
fn cpu_ns() -> Option<u64> {
    std::fs::read_to_string("/proc/thread-self/schedstat").ok()?.split_whitespace().next()?.parse().ok()
}

fn main() {
    let mut f = common::fixture(4096);
    let ticks = 200_000;
    let (Some(cpu0), wall0) = (cpu_ns(), std::time::Instant::now()) else {
        eprintln!("/proc/thread-self/schedstat is not available on this system");
        return;
    };
    for k in 0..ticks {
        let now = k as f64 * 1e-3;
        // A new skeleton every 33 ticks (30 Hz camera, 1 kHz control).
        if k % 33 == 0 {
            f.operator.time_s = now;
        }
        std::hint::black_box(common::safety_tick(&mut f, now));
    }
    let cpu_us = (cpu_ns().unwrap_or(cpu0) - cpu0) as f64 / ticks as f64 / 1e3;
    let wall_us = wall0.elapsed().as_secs_f64() * 1e6 / ticks as f64;
    println!("safety tick: {cpu_us:.2} µs on-CPU, {wall_us:.2} µs wall, per tick ({ticks} ticks)");
}
