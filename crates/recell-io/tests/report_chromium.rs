//! The report renders in a real headless Chromium without script errors, and
//! its time slider moves the scene (the page's `#selftest` moves the slider
//! and records the outcome on `<body data-selftest>`). Ignored by default:
//! it needs Chromium, which `.ci/run` installs (Debian's `chromium`) before
//! it runs the ignored tests.

use recell_io::report::{sample_report, write_html};

#[test]
#[ignore = "needs Chromium; .ci/run runs it (cargo test -- --ignored)"]
fn report_renders_and_slider_moves_the_scene() {
    let browser = recell_testkit::require_chromium();
    let dir = std::env::temp_dir().join(format!("recell-report-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("report.html");
    write_html(&path, &sample_report()).unwrap();
    let url = format!("file://{}#selftest", path.display());
    let dom = recell_testkit::dump_dom(browser, &url, &dir.join("profile"));
    std::fs::remove_dir_all(&dir).ok();
    let dom = dom.expect("chromium failed");
    let errors = recell_testkit::script_errors(&dom);
    assert_eq!(errors, "", "script errors in the page");
    let body = dom.split("<body").nth(1).and_then(|s| s.split('>').next()).unwrap_or("");
    assert!(dom.contains("data-selftest=\"pass\""), "slider self-test did not pass: <body{body}>");
    assert!(dom.contains("data-frames=\"50\""));
    // The frame's one operator capsule is drawn as a capsule.
    assert!(dom.contains("data-operator-capsules=\"1\""), "<body{body}>");
    // The drawing happened: Gantt bars, the base marker, plot lines.
    assert!(dom.matches("<rect").count() >= 2);
    assert!(dom.contains("id=\"base\""));
    assert!(dom.contains("<polyline"));
}
