//! The report renders in a real headless Chromium without script errors, and
//! its time slider moves the scene (the page's `#selftest` moves the slider
//! and records the outcome on `<body data-selftest>`). Skipped, with a
//! message, where Chromium is not installed (`.ci/run` installs Debian's
//! `chromium`).

use std::process::Command;

use recell_io::report::{sample_report, write_html};

fn chromium() -> Option<&'static str> {
    ["chromium", "chromium-browser", "google-chrome"]
        .into_iter()
        .find(|c| Command::new(c).arg("--version").output().map(|o| o.status.success()).unwrap_or(false))
}

#[test]
fn report_renders_and_slider_moves_the_scene() {
    let Some(browser) = chromium() else {
        eprintln!("SKIPPED: no Chromium found (apt-get install chromium); .ci/run installs it");
        return;
    };
    let dir = std::env::temp_dir().join(format!("recell-report-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("report.html");
    write_html(&path, &sample_report()).unwrap();
    let url = format!("file://{}#selftest", path.display());
    let profile = dir.join("profile");
    let out = Command::new(browser)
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
        .arg(format!("--user-data-dir={}", profile.display()))
        .arg("--dump-dom")
        .arg(&url)
        .output()
        .unwrap();
    let dom = String::from_utf8_lossy(&out.stdout);
    std::fs::remove_dir_all(&dir).ok();
    assert!(out.status.success(), "chromium failed: {}", String::from_utf8_lossy(&out.stderr));
    let errors = dom.split("<pre id=\"errors\">").nth(1).and_then(|s| s.split("</pre>").next()).unwrap_or("missing");
    assert_eq!(errors, "", "script errors in the page");
    let body = dom.split("<body").nth(1).and_then(|s| s.split('>').next()).unwrap_or("");
    assert!(dom.contains("data-selftest=\"pass\""), "slider self-test did not pass: <body{body}>");
    assert!(dom.contains("data-frames=\"50\""));
    // The drawing happened: Gantt bars, the base marker, plot lines.
    assert!(dom.matches("<rect").count() >= 2);
    assert!(dom.contains("id=\"base\""));
    assert!(dom.contains("<polyline"));
}
