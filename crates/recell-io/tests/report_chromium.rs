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

/// A report whose strings try to inject markup (`</script><script>…`,
/// `<!--<script>`, quoted attributes, `<img onerror>`) and whose numbers
/// include NaN, ±inf and ±1e308: the page draws without script errors,
/// nothing injected runs, the strings show as text, and the values that
/// cannot be drawn are left out and counted.
#[test]
#[ignore = "needs Chromium; .ci/run runs it (cargo test -- --ignored)"]
fn hostile_strings_and_extreme_values_neither_inject_nor_break_the_page() {
    let browser = recell_testkit::require_chromium();
    let dir = std::env::temp_dir().join(format!("recell-report-hostile-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("report.html");
    write_html(&path, &recell_io::report::hostile_sample_report()).unwrap();
    let url = format!("file://{}#selftest", path.display());
    let dom = recell_testkit::dump_dom(browser, &url, &dir.join("profile"));
    std::fs::remove_dir_all(&dir).ok();
    let dom = dom.expect("chromium failed");
    assert_eq!(recell_testkit::script_errors(&dom), "", "script errors in the page");
    let body = dom.split("<body").nth(1).and_then(|s| s.split('>').next()).unwrap_or("");
    assert!(!body.contains("data-injected"), "injected script ran: <body{body}>");
    assert!(!dom.contains("<img"), "an injected element is in the page");
    assert!(dom.contains("data-selftest=\"pass\""), "<body{body}>");
    // 50 frames, three with values that cannot be drawn.
    assert!(dom.contains("data-frames=\"47\""), "<body{body}>");
    // The hostile strings are text: in the summary table, the Gantt tooltip, the settings.
    assert!(dom.contains(
        "&lt;/script&gt;&lt;script&gt;document.body.dataset.injected='1'&lt;/script&gt;&lt;!--&lt;script&gt;"
    ));
    assert!(dom.contains("left out of this report") && dom.contains("9 values not finite"));
    assert!(dom.matches("<rect").count() >= 2 && dom.contains("<polyline"));
}
