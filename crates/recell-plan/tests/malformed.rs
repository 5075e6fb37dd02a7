//! Malformed inputs of each kind are rejected with a message that says what
//! and where.

use std::path::Path;

use recell_plan::bundled::{BOLT_CELL_TOML, BOLT_TASKS_CSV, bolt_cell, bolt_tasks};
use recell_plan::io::{cell_from_toml_str, load_tasks, tasks_from_csv_str, tasks_from_toml_str};
use recell_plan::{Instance, PlanError};

fn csv_with(edit: impl Fn(&str) -> String) -> String {
    edit(BOLT_TASKS_CSV)
}

fn instance_error(csv: &str, cell: &str) -> String {
    let tasks = tasks_from_csv_str("tasks.csv", csv).unwrap();
    let cell = cell_from_toml_str("cell.toml", cell).unwrap();
    Instance::new(&tasks, &cell).unwrap_err().to_string()
}

#[test]
fn unknown_predecessor_and_zone() {
    let e = instance_error(&csv_with(|s| s.replace(",D45;D5,", ",D45;D99,")), BOLT_CELL_TOML);
    assert_eq!(e, "task D46: unknown predecessor `D99`");
    let e = instance_error(&csv_with(|s| s.replacen(",tray,", ",attic,", 1)), BOLT_CELL_TOML);
    assert_eq!(e, "task D40: unknown zone `attic`");
    let cell = BOLT_CELL_TOML.replace("start_zone = \"robot_station\"", "start_zone = \"garage\"");
    let e = instance_error(BOLT_TASKS_CSV, &cell);
    assert_eq!(e, "agent robot: unknown start zone `garage`");
}

#[test]
fn duplicate_ids() {
    let e = instance_error(&csv_with(|s| s.replace("D17,P14", "D16,P14")), BOLT_CELL_TOML);
    assert_eq!(e, "duplicate task id `D16`");
    let cell = BOLT_CELL_TOML.replace("id = \"section4\"", "id = \"section5\"");
    let e = instance_error(BOLT_TASKS_CSV, &cell);
    assert_eq!(e, "duplicate zone id `section5`");
}

#[test]
fn precedence_cycle_is_printed() {
    // D3 needs D5, which needs D4, which needs D3.
    let e = instance_error(
        &csv_with(|s| s.replace("front_connector,bolt,D2,", "front_connector,bolt,D2;D5,")),
        BOLT_CELL_TOML,
    );
    assert!(e.starts_with("precedence cycle: "), "{e}");
    let cycle: Vec<&str> = e.trim_start_matches("precedence cycle: ").split(" -> ").collect();
    assert_eq!(cycle.first(), cycle.last());
    let mut members: Vec<&str> = cycle[..cycle.len() - 1].to_vec();
    members.sort();
    assert_eq!(members, ["D3", "D4", "D5"]);
    // Each printed arrow is a precedence of the table: a -> b means a must precede b.
    let tasks =
        tasks_from_csv_str("t", &csv_with(|s| s.replace("front_connector,bolt,D2,", "front_connector,bolt,D2;D5,")))
            .unwrap();
    for w in cycle.windows(2) {
        let b = tasks.iter().find(|t| t.id == w[1]).unwrap();
        assert!(b.predecessors.iter().any(|p| p == w[0]), "{} does not precede {}", w[0], w[1]);
    }
}

#[test]
fn task_no_agent_can_do() {
    // D1 robot-only, and a cell without robots.
    let csv = csv_with(|s| {
        s.replace(
            "D1,F1-56,fastener,56,Bolts for Top Cover,40,90,cover,bolt,,nutrunner,346,",
            "D1,F1-56,fastener,56,Bolts for Top Cover,40,90,cover,bolt,,,,",
        )
    });
    let mut cell = bolt_cell();
    cell.agents.retain(|a| a.kind == recell_plan::AgentKind::Human);
    let tasks = tasks_from_csv_str("t", &csv).unwrap();
    let e = Instance::new(&tasks, &cell).unwrap_err().to_string();
    assert_eq!(e, "task D1: no agent can do it (durations for: robot; agents in the cell: human)");
}

#[test]
fn zone_without_coordinates() {
    let cell = BOLT_CELL_TOML.replace("x_m = 1.35\ny_m = 0.50\nz_m = 0.40\n", "");
    let e = instance_error(BOLT_TASKS_CSV, &cell);
    assert_eq!(e, "zone section5: no coordinates (x_m, y_m) and no travel_time_s row for it");
}

#[test]
fn negative_or_nan_durations() {
    let e = instance_error(
        &csv_with(|s| s.replace(",nutrunner,34,nutrunner_ee,60,", ",nutrunner,-34,nutrunner_ee,60,")),
        BOLT_CELL_TOML,
    );
    assert_eq!(e, "task D3 human_s: -34: expected a finite number in [0, 1000000] s");
    let e = instance_error(
        &csv_with(|s| s.replace(",nutrunner,34,nutrunner_ee,60,", ",nutrunner,34,nutrunner_ee,NaN,")),
        BOLT_CELL_TOML,
    );
    assert_eq!(e, "task D3 robot_s: NaN: expected a finite number in [0, 1000000] s");
    let cell = BOLT_CELL_TOML.replace("tool_change_s = 15.0", "tool_change_s = -1.0");
    assert_eq!(
        instance_error(BOLT_TASKS_CSV, &cell),
        "agent robot tool_change_s: -1: expected a finite number in [0, 1000000] s"
    );
    let cell = BOLT_CELL_TOML.replace("speed_m_per_s = 0.5", "speed_m_per_s = 0.0");
    assert_eq!(
        instance_error(BOLT_TASKS_CSV, &cell),
        "agent robot speed_m_per_s: 0: expected a finite number in (0, 20] m/s"
    );
}

#[test]
fn extreme_numbers_are_refused_naming_file_row_and_field() {
    // Regression (issue 20): NaN and infinite NA/TAA were accepted, a zone
    // at x = 1e308 gave an infinite makespan, huge durations broke the
    // schedule's own check.
    let origins_for = |csv: &str, cell: &str| {
        let table = recell_plan::io::table_from_csv_str("tasks.csv", csv).unwrap();
        let mut o = recell_plan::Origins {
            tasks_file: "tasks.csv".into(),
            task_rows: table.rows.clone(),
            ..Default::default()
        };
        recell_plan::io::cell_origins(&mut o, "cell.toml", cell);
        let spec = cell_from_toml_str("cell.toml", cell).unwrap();
        Instance::new_located(&table.tasks, &spec, &o).unwrap_err().to_string()
    };
    // D3 is row 4 of the table; its na is 30, its taa 70.
    let csv =
        csv_with(|s| s.replace("Bolts for Electrical Connector,30,70,", "Bolts for Electrical Connector,NaN,70,"));
    assert_eq!(
        origins_for(&csv, BOLT_CELL_TOML),
        "tasks.csv row 4, column na: task D3 na: NaN: expected a finite number in [-100, 100]"
    );
    let csv =
        csv_with(|s| s.replace("Bolts for Electrical Connector,30,70,", "Bolts for Electrical Connector,30,inf,"));
    assert!(origins_for(&csv, BOLT_CELL_TOML).starts_with("tasks.csv row 4, column taa: task D3 taa: inf"));
    let csv = csv_with(|s| s.replace(",nutrunner,34,nutrunner_ee,60,", ",nutrunner,1e308,nutrunner_ee,60,"));
    assert!(origins_for(&csv, BOLT_CELL_TOML).starts_with("tasks.csv row 4, column human_s: task D3 human_s: 1e308"));
    let cell = BOLT_CELL_TOML.replacen("x_m = 1.35", "x_m = 1e308", 1);
    let e = origins_for(BOLT_TASKS_CSV, &cell);
    assert!(e.starts_with("cell.toml row ") && e.contains("column x_m") && e.contains("1e308"), "{e}");
    // Meaning errors name the row too.
    let csv = csv_with(|s| s.replace(",front_connector,bolt,D2,", ",front_connector,bolt,D99,"));
    assert_eq!(
        origins_for(&csv, BOLT_CELL_TOML),
        "tasks.csv row 4, column predecessors: task D3: unknown predecessor `D99`"
    );
    let csv = csv_with(|s| s.replace(",front_connector,bolt,D2,", ",nowhere,bolt,D2,"));
    assert_eq!(origins_for(&csv, BOLT_CELL_TOML), "tasks.csv row 4, column zone: task D3: unknown zone `nowhere`");
}

#[test]
fn wrong_column_types_name_the_row() {
    // CSV: row 4 of the file is D3.
    let csv = csv_with(|s| s.replace(",nutrunner,34,nutrunner_ee,60,", ",nutrunner,thirty,nutrunner_ee,60,"));
    let e = tasks_from_csv_str("tasks.csv", &csv).unwrap_err().to_string();
    assert_eq!(e, "tasks.csv row 4, column human_s: expected a number, found `thirty`");
    // Missing column.
    let csv = csv_with(|s| s.replacen("robot_s", "robot_time", 1));
    let e = tasks_from_csv_str("tasks.csv", &csv).unwrap_err().to_string();
    assert_eq!(e, "tasks.csv row 1, column robot_s: missing column `robot_s` in the header");
    // A duration without a tool.
    let csv = csv_with(|s| s.replace(",nutrunner,34,nutrunner_ee,60,", ",,34,nutrunner_ee,60,"));
    let e = tasks_from_csv_str("tasks.csv", &csv).unwrap_err().to_string();
    assert_eq!(e, "tasks.csv row 4, column human_tool: task D3 has a duration but no tool");
    // XLSX made by tools/plan_csv_to_xlsx.py with text in row 5's human_s (D4).
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/bad_duration_type.xlsx");
    let e = load_tasks(&path).unwrap_err().to_string();
    assert!(
        e.ends_with("bad_duration_type.xlsx row 5, column human_s: expected a number, found `about a minute`"),
        "{e}"
    );
    // TOML: a string where a number belongs; the message gives the line.
    let toml = "[[task]]\nid = \"A\"\nzone = \"z\"\nhuman = { duration_s = \"ten\", tool = \"hand\" }\n";
    let e = tasks_from_toml_str("tasks.toml", toml).unwrap_err();
    assert!(matches!(e, PlanError::Parse { row: Some(4), .. }), "{e}");
    // Cell: unknown field.
    let e = cell_from_toml_str("cell.toml", &BOLT_CELL_TOML.replace("tool_change_s = 5.0", "tool_swap_s = 5.0"))
        .unwrap_err();
    assert!(e.to_string().contains("tool_swap_s"), "{e}");
}

#[test]
fn unknown_format_and_missing_file() {
    let e = load_tasks(Path::new("tasks.json")).unwrap_err().to_string();
    assert!(e.contains("unknown task-table format"), "{e}");
    let e = load_tasks(Path::new("/nonexistent/tasks.csv")).unwrap_err();
    assert!(matches!(e, PlanError::Io { .. }), "{e}");
    // The bundled data itself is fine.
    assert_eq!(bolt_tasks().len(), 46);
}

mod zip_bombs {
    //! Zip bombs in an XLSX task table: built here, each refused before more
    //! than its bound is inflated, naming the file and the bound.

    use std::io::Write;

    use recell_plan::io::{MAX_ZIP_ENTRIES, table_from_spreadsheet_bytes};
    use zip::write::SimpleFileOptions;

    const SHEET: &str = "xl/worksheets/sheet1.xml";

    /// A zip with one deflated entry `name` holding `data`.
    fn one_entry_zip(name: &str, data: &[u8]) -> Vec<u8> {
        let mut w = zip::ZipWriter::new(std::io::Cursor::new(Vec::new()));
        let deflated = SimpleFileOptions::default().compression_method(zip::CompressionMethod::Deflated);
        w.start_file(name, deflated).unwrap();
        w.write_all(data).unwrap();
        w.finish().unwrap().into_inner()
    }

    /// Sets the uncompressed size the local header and the central directory
    /// of the (only) entry declare.
    fn declare_size(zip: &mut [u8], size: u32) {
        let find = |zip: &[u8], sig: &[u8]| zip.windows(4).position(|w| w == sig).unwrap();
        let local = find(zip, b"PK\x03\x04");
        zip[local + 22..local + 26].copy_from_slice(&size.to_le_bytes());
        let central = find(zip, b"PK\x01\x02");
        zip[central + 24..central + 28].copy_from_slice(&size.to_le_bytes());
    }

    fn refused(bytes: Vec<u8>) -> String {
        table_from_spreadsheet_bytes("bomb.xlsx", bytes).unwrap_err().to_string()
    }

    #[test]
    fn an_entry_that_inflates_past_its_declared_size_is_refused_after_that_size() {
        // 16 MiB of zeros deflate to about 16 KB; the entry declares 1000 bytes.
        let zeros = vec![0u8; 16 << 20];
        let mut bomb = one_entry_zip(SHEET, &zeros);
        assert!(bomb.len() < 100_000, "{} bytes", bomb.len());
        declare_size(&mut bomb, 1000);
        let e = refused(bomb);
        assert!(e.starts_with("bomb.xlsx: "), "{e}");
        assert!(e.contains(&format!("zip entry '{SHEET}' inflates to more than the 1000 bytes it declares")), "{e}");
    }

    #[test]
    fn declared_sizes_beyond_the_bound_are_refused_before_inflating() {
        let mut bomb = one_entry_zip(SHEET, b"<worksheet/>");
        // 3 GiB declared: refused from the central directory alone.
        declare_size(&mut bomb, 3 << 30);
        let e = refused(bomb);
        assert!(e.starts_with("bomb.xlsx: "), "{e}");
        assert!(e.contains("declares more than 268435456 bytes (256 MiB) uncompressed"), "{e}");
        assert!(e.contains(&format!("entry '{SHEET}' alone 3221225472 bytes")), "{e}");
    }

    #[test]
    fn too_many_entries_are_refused() {
        let mut w = zip::ZipWriter::new(std::io::Cursor::new(Vec::new()));
        let stored = SimpleFileOptions::default().compression_method(zip::CompressionMethod::Stored);
        for k in 0..=MAX_ZIP_ENTRIES {
            w.start_file(format!("e{k}"), stored).unwrap();
        }
        let e = refused(w.finish().unwrap().into_inner());
        assert!(e.starts_with("bomb.xlsx: "), "{e}");
        assert!(e.contains("holds 10001 entries; a spreadsheet task table may hold at most 10000"), "{e}");
    }
}
