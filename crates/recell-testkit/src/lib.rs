//! Test helpers shared by recell's crates.
//!
//! [`CountingAllocator`] counts allocations per thread, so a test measures
//! only what its own thread allocates while the test harness and other tests
//! run beside it. Install it in a test binary and read [`allocations`]
//! before and after the code that must not allocate:
//!
//! ```text
//! #[global_allocator]
//! static GLOBAL: recell_testkit::CountingAllocator = recell_testkit::CountingAllocator;
//!
//! let before = recell_testkit::allocations();
//! hot_path();
//! assert_eq!(recell_testkit::allocations(), before);
//! ```
#![warn(missing_docs)]
// The counting allocator forwards to the system allocator: the one unsafe
// code in the workspace, which denies it everywhere else.
#![allow(unsafe_code)]

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

thread_local! {
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

/// The system allocator, counting every allocation (and reallocation) on the
/// thread that makes it.
pub struct CountingAllocator;

fn count() {
    // `try_with`: the thread-local may already be gone while a thread exits.
    let _ = ALLOCATIONS.try_with(|c| c.set(c.get() + 1));
}

unsafe impl GlobalAlloc for CountingAllocator {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count();
        unsafe { System.alloc(layout) }
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        count();
        unsafe { System.alloc_zeroed(layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count();
        unsafe { System.realloc(ptr, layout, new_size) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}

/// Allocations made so far on the calling thread (while
/// [`CountingAllocator`] is the global allocator).
pub fn allocations() -> usize {
    ALLOCATIONS.with(Cell::get)
}

/// A headless Chromium on this machine (`chromium`, `chromium-browser` or
/// `google-chrome`), if any.
pub fn chromium() -> Option<&'static str> {
    ["chromium", "chromium-browser", "google-chrome"]
        .into_iter()
        .find(|c| std::process::Command::new(c).arg("--version").output().map(|o| o.status.success()).unwrap_or(false))
}

/// Opens `url` in headless Chromium (no network, a fresh profile under
/// `profile_dir`, 5 s of virtual time) and returns the DOM after the
/// scripts ran, or Chromium's error output.
pub fn dump_dom(browser: &str, url: &str, profile_dir: &std::path::Path) -> Result<String, String> {
    let out = std::process::Command::new(browser)
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-quic",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--virtual-time-budget=5000",
        ])
        .arg(format!("--user-data-dir={}", profile_dir.display()))
        .arg("--dump-dom")
        .arg(url)
        .output()
        .map_err(|e| format!("{browser}: {e}"))?;
    if !out.status.success() {
        return Err(String::from_utf8_lossy(&out.stderr).into_owned());
    }
    Ok(String::from_utf8_lossy(&out.stdout).into_owned())
}

/// The text of the report page's `<pre id="errors">` (empty when no script failed).
pub fn script_errors(dom: &str) -> &str {
    dom.split("<pre id=\"errors\">").nth(1).and_then(|s| s.split("</pre>").next()).unwrap_or("missing")
}

/// The environment variable that marks the re-run inside the namespace.
const NETNS_CHILD_ENV: &str = "RECELL_TESTKIT_NETNS_CHILD";

/// For tests that put traffic on a network: runs the calling test `test`
/// (its exact name in this test binary) again inside a new network namespace
/// whose only interface is loopback, with multicast on it and a multicast
/// route, so that nothing (DDS discovery included) leaves it. Returns `true`
/// in that child run (go on with the test body; print `"<test> ok"` at its
/// end) and `false` in the parent, after the child passed. Panics when the
/// Python module `python_module` is missing or no namespace can be created:
/// such tests are `#[ignore]`d (see [`require_python_module`]).
pub fn in_loopback_netns(test: &str, python_module: &str) -> bool {
    if std::env::var_os(NETNS_CHILD_ENV).is_some() {
        return true;
    }
    require_python_module(python_module);
    in_loopback_namespace(test)
}

/// A test that needs something outside Rust (a Python package, Chromium, a
/// network namespace) is `#[ignore]`d with that reason, so that a run
/// without the peer never looks like a pass. `.ci/run` installs the peers
/// and runs them with `cargo test --workspace --release -- --ignored`. Once
/// running, such a test fails when its peer is missing; this panics with
/// the command that installs `module`.
pub fn require_python_module(module: &str) {
    let have = std::process::Command::new("python3").args(["-c", &format!("import {module}")]).output();
    if !matches!(have, Ok(o) if o.status.success()) {
        let package = module.split('.').next().unwrap_or(module);
        panic!("this test needs the Python package `{package}`: pip install {package} (.ci/run installs it)");
    }
}

/// Chromium's command, or a panic that says how to install it (see
/// [`require_python_module`] for why peers panic).
pub fn require_chromium() -> &'static str {
    chromium().unwrap_or_else(|| panic!("this test needs Chromium: apt-get install chromium (.ci/run installs it)"))
}

/// [`in_loopback_netns`] for tests that need no Python peer.
pub fn in_loopback_namespace(test: &str) -> bool {
    use std::process::Command;
    if std::env::var_os(NETNS_CHILD_ENV).is_some() {
        return true;
    }
    let probe = Command::new("unshare").args(["-n", "true"]).status();
    if !matches!(probe, Ok(s) if s.success()) {
        panic!("this test needs a network namespace: unshare -n, which needs root (CI runs as root)");
    }
    let exe = std::env::current_exe().expect("the test binary");
    let script =
        "ip link set lo up && ip link set lo multicast on && ip route add 224.0.0.0/4 dev lo && exec \"$0\" \"$@\"";
    let out = Command::new("unshare")
        .args(["-n", "sh", "-c", script])
        .arg(&exe)
        .args([test, "--exact", "--include-ignored", "--nocapture", "--test-threads=1"])
        .env(NETNS_CHILD_ENV, "1")
        .output()
        .expect("unshare");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    println!("{stdout}");
    assert!(out.status.success(), "namespace run failed:\n{stdout}\n{stderr}");
    assert!(stdout.contains(&format!("{test} ok")), "{stdout}\n{stderr}");
    false
}

#[cfg(test)]
mod tests {
    use super::*;

    #[global_allocator]
    static GLOBAL: CountingAllocator = CountingAllocator;

    #[test]
    fn counts_this_threads_allocations_only() {
        let before = allocations();
        let v: Vec<u64> = Vec::with_capacity(16);
        assert_eq!(allocations(), before + 1);
        drop(v);
        let other = std::thread::spawn(|| {
            let _w: Vec<u8> = Vec::with_capacity(8);
            allocations()
        });
        assert!(other.join().unwrap() >= 1);
        // Spawning allocates on this thread too, but the other thread's
        // vector is not counted here.
        let after_spawn = allocations();
        let x = 1 + 1;
        assert_eq!(x, 2);
        assert_eq!(allocations(), after_spawn);
    }
}
