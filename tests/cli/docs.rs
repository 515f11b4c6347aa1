//! The documented figures are what their commands print.
//!
//! Each table in the docs that gives its command is run here, and every figure it
//! shows must match what the program prints now, to the digits the table shows. A
//! change that moves the numbers fails here until the table is re-run and updated.
//!
//! Monte Carlo rows depend on (seed, configuration, run) alone, so a row can be run
//! on its own. By default a fixed sample of each table's rows is run (about a
//! minute on 2 cores); `GYROCOMPASS_DOCS_FULL=1` runs every row. Wall-time columns
//! (`ms/meas`, measurements/s) are not compared: they are the machine's.

use serde_json::Value;
use std::process::Command;

fn bin() -> &'static str {
    env!("CARGO_BIN_EXE_gyrocompass")
}

fn doc(name: &str) -> String {
    let p = format!("{}/docs/{name}", env!("CARGO_MANIFEST_DIR"));
    std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("{p}: {e}"))
}

fn full() -> bool {
    std::env::var_os("GYROCOMPASS_DOCS_FULL").is_some()
}

/// Every `every`-th row (and the last), or all of them in a full run.
fn sample<T>(rows: Vec<T>, every: usize) -> Vec<T> {
    let n = rows.len();
    rows.into_iter()
        .enumerate()
        .filter(|(i, _)| full() || i % every == 0 || *i + 1 == n)
        .map(|(_, r)| r)
        .collect()
}

fn run(args: &[String]) -> String {
    let o = Command::new(bin()).args(args).output().unwrap();
    assert!(
        o.status.success(),
        "gyrocompass {}: {}",
        args.join(" "),
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8(o.stdout).unwrap()
}

/// Split a shell-like command line (double quotes only, as the docs write them).
fn words(line: &str) -> Vec<String> {
    let mut out = vec![];
    let mut cur = String::new();
    let mut quoted = false;
    let mut any = false;
    for c in line.chars() {
        match c {
            '"' => {
                quoted = !quoted;
                any = true;
            }
            c if c.is_whitespace() && !quoted => {
                if any || !cur.is_empty() {
                    out.push(std::mem::take(&mut cur));
                }
                any = false;
            }
            c => cur.push(c),
        }
    }
    if any || !cur.is_empty() {
        out.push(cur);
    }
    out
}

/// `args` with `flag`'s value replaced (or the flag added).
fn with(mut args: Vec<String>, flag: &str, value: &str) -> Vec<String> {
    match args.iter().position(|a| a == flag) {
        Some(i) => args[i + 1] = value.to_string(),
        None => args.extend([flag.to_string(), value.to_string()]),
    }
    args
}

/// `x` printed with as many decimals as `shown` has.
fn as_shown(x: f64, shown: &str) -> String {
    let decimals = shown.split_once('.').map_or(0, |(_, f)| f.len());
    if x.is_nan() {
        return "nan".into();
    }
    format!("{x:.decimals$}")
}

/// Under `UPDATE_DOCS=1`, note a row to rewrite (and say so); otherwise false.
fn update(fixes: &mut Vec<(String, String)>, old: &str, new: &str) -> bool {
    if std::env::var_os("UPDATE_DOCS").is_none() {
        return false;
    }
    if old != new {
        fixes.push((old.to_string(), new.to_string()));
    }
    true
}

fn write_fixes(name: &str, fixes: Vec<(String, String)>) {
    if fixes.is_empty() {
        return;
    }
    let p = format!("{}/docs/{name}", env!("CARGO_MANIFEST_DIR"));
    let mut text = doc(name);
    for (old, new) in &fixes {
        eprintln!("{name}:\n- {old}\n+ {new}");
        text = text.replacen(old.as_str(), new, 1);
    }
    std::fs::write(&p, text).unwrap();
}

/// The cells of the first markdown table in `text` whose header starts with
/// `header`, a row each (the cells before the first `|` and after the last are
/// empty, so a row's first cell is at 1).
fn table(text: &str, header: &str) -> Vec<Vec<String>> {
    text.lines()
        .skip_while(|l| !l.starts_with(header))
        .skip(2)
        .take_while(|l| l.starts_with('|'))
        .map(|l| l.split('|').map(|c| c.trim().to_string()).collect())
        .collect()
}

fn num(v: &Value, key: &str) -> f64 {
    v[key].as_f64().unwrap_or_else(|| panic!("no number `{key}` in {v}"))
}

/// The text tables `montecarlo` prints, each under its command in a fenced block:
/// every sampled row is run alone and must print the same figures, the wall-time
/// column aside.
#[test]
fn the_monte_carlo_tables_in_the_performance_page_are_what_the_program_prints() {
    let page = doc("performance.md");
    let lines: Vec<&str> = page.lines().collect();
    let mut tables = 0;
    let mut fixes = vec![];
    for (i, l) in lines.iter().enumerate() {
        let Some(cmd) = l.trim().strip_prefix("cargo run --release -- montecarlo ") else {
            continue;
        };
        let fence = (i + 1..lines.len()).find(|&j| lines[j].starts_with("```")).unwrap();
        let header = lines[fence + 1];
        assert!(header.starts_with("profile"), "performance.md:{}: no table header", fence + 2);
        let ms_col = header.split_whitespace().position(|w| w == "ms/meas").unwrap();
        let rows: Vec<&str> = lines[fence + 2..]
            .iter()
            .take_while(|r| !r.starts_with("```") && !r.contains("measurements in"))
            .copied()
            .collect();
        assert!(!rows.is_empty());
        tables += 1;
        let base = words(cmd);
        for row in sample(rows, 4) {
            let f: Vec<&str> = row.split_whitespace().collect();
            let mut args = vec!["montecarlo".to_string()];
            args.extend(base.iter().cloned());
            let args = with(args, "--profile", f[0]);
            let args = with(args, "--lat", f[1]);
            let args = with(args, "--scheme", f[2]);
            let args = with(args, "--drift", f[3]);
            let args = with(args, "--format", "text");
            let out = run(&args);
            let got = out.lines().nth(1).unwrap();
            // The header splits "bias′ (±se)" in two words as the rows do.
            let strip = |s: &str| {
                let mut w: Vec<String> = s.split_whitespace().map(String::from).collect();
                w.remove(ms_col);
                w.join(" ")
            };
            if update(&mut fixes, row, if strip(row) == strip(got) { row } else { got }) {
                continue;
            }
            assert_eq!(
                strip(row),
                strip(got),
                "performance.md: this row no longer matches `gyrocompass {}`; re-run the table's command and update it",
                args.join(" ")
            );
        }
    }
    assert_eq!(tables, 2, "the performance page's two Monte Carlo tables");
    write_fixes("performance.md", fixes);
}

/// "Stopping at a target": `montecarlo --profile P --lat L --target T -n 1000
/// --seed 1`, one row each.
#[test]
fn the_target_table_in_the_performance_page_is_what_the_program_prints() {
    let page = doc("performance.md");
    let start = page.find("`montecarlo --profile P --lat L --target T -n 1000 --seed 1`").unwrap();
    let rows: Vec<Vec<String>> = table(&page[start..], "| profile")
        .into_iter()
        .map(|c| c.iter().map(|x| x.replace("**", "")).collect::<Vec<_>>())
        .filter(|c| c.len() >= 8 && c[4].starts_with("2 ×"))
        .collect();
    assert!(rows.len() >= 4, "{rows:?}");
    // The cheap rows by default (the 70° and dup4m 55.7° rows run an hour of
    // device time each).
    let rows: Vec<_> = rows
        .into_iter()
        .filter(|c| full() || c[2] == "35°" || (c[1] == "dup4" && c[2] == "55.7°"))
        .collect();
    for c in rows {
        let args: Vec<String> = [
            "montecarlo",
            "--profile",
            &c[1],
            "--lat",
            c[2].trim_end_matches('°'),
            "--target",
            &c[3],
            "-n",
            "1000",
            "--seed",
            "1",
            "--json",
        ]
        .iter()
        .map(|s| s.to_string())
        .collect();
        let v: Value = serde_json::from_str(&run(&args)).unwrap();
        let r = &v["configs"][0];
        let dwell = format!("2 × {} s", num(r, "dwell_s"));
        let times: Vec<&str> = c[7].trim_end_matches(" min").split(" / ").collect();
        let got = vec![
            dwell,
            as_shown(num(r, "within_target"), &c[5]),
            as_shown(num(r, "coverage_p90"), &c[6]),
            as_shown(num(r, "device_time_s") / 60.0, times[0]),
            as_shown(num(r, "device_time_p90_s") / 60.0, times[1]),
            as_shown(num(r, "device_time_max_s") / 60.0, times[2]),
        ];
        let shown = vec![
            c[4].clone(),
            c[5].clone(),
            c[6].clone(),
            times[0].into(),
            times[1].into(),
            times[2].into(),
        ];
        assert_eq!(
            shown,
            got,
            "performance.md's target row {c:?} no longer matches `gyrocompass {}`",
            args.join(" ")
        );
    }
}

/// error-budget.md's knock detection table: `montecarlo -n 100 --scheme S --fault
/// "bump_at=T,bump_az=K,bump_tilt=0"` at 55.7°, one cell a row.
#[test]
fn the_knock_detection_table_is_what_the_program_prints() {
    let page = doc("error-budget.md");
    let start = page.find("**Detection table**").unwrap();
    let rows = table(&page[start..], "| scheme | turn");
    assert_eq!(rows.len(), 55, "5 knocks × 11 turns");
    let mut fixes = vec![];
    // By default the knocks of 1° (the goal's cells) and one of 0.25°.
    let rows: Vec<_> = rows
        .into_iter()
        .filter(|c| full() || c[3] == "1" || (c[3] == "0.25" && c[2].contains("265.5")))
        .collect();
    for c in rows {
        let t = c[2].rsplit_once('(').unwrap().1.trim_end_matches(" s)");
        let args: Vec<String> = [
            "montecarlo",
            "-n",
            "100",
            "--lat",
            "55.7",
            "--scheme",
            &c[1],
            "--fault",
            &format!("bump_at={t},bump_az={},bump_tilt=0", c[3]),
            "--json",
        ]
        .iter()
        .map(|s| s.to_string())
        .collect();
        let v: Value = serde_json::from_str(&run(&args)).unwrap();
        let r = &v["configs"][0];
        let passed = num(r, "n");
        let total = passed + num(r, "failures");
        let within = num(r, "coverage_p90") * passed;
        let worst = if passed > 0.0 { num(r, "max_abs_deg") * 60.0 } else { f64::NAN };
        let got = [
            as_shown(num(r, "failures") / total, &c[4]),
            as_shown(within / total, &c[5]),
            as_shown((passed - within) / total, &c[6]),
            as_shown(worst, &c[7]),
        ];
        let line =
            format!("| {} |", c[1..4].iter().chain(&got).cloned().collect::<Vec<_>>().join(" | "));
        let old = format!("| {} |", c[1..8].join(" | "));
        if update(&mut fixes, &old, &line) {
            continue;
        }
        assert_eq!(
            c[4..8].to_vec(),
            got,
            "error-budget.md's knock row {c:?} no longer matches `gyrocompass {}`",
            args.join(" ")
        );
    }
    write_fixes("error-budget.md", fixes);
}

/// "Standing clear of the vehicle": `montecarlo --profile dup4 --lat L --lon 37.6
/// --field F --target 10′ -n 1000 --seed 1 --date 2026-12-22`, one row each (the
/// 70° rows only in a full run).
#[test]
fn the_field_table_in_the_performance_page_is_what_the_program_prints() {
    let page = doc("performance.md");
    let start = page.find("## Standing clear of the vehicle").unwrap();
    let rows: Vec<Vec<String>> = table(&page[start..], "| latitude")
        .into_iter()
        .map(|c| c.iter().map(|x| x.replace("**", "")).collect::<Vec<_>>())
        .collect();
    assert!(rows.len() >= 10, "{rows:?}");
    let rows: Vec<_> = rows.into_iter().filter(|c| full() || c[1] != "70°").collect();
    for c in rows {
        let lat = c[1].trim_end_matches('°');
        let mut args: Vec<String> =
            ["montecarlo", "--profile", "dup4", "--lat", lat, "--lon", "37.6"]
                .iter()
                .map(|s| s.to_string())
                .collect();
        let (field, scheme) = match c[2].split_once(", `--scheme ") {
            Some((f, s)) => (f.to_string(), Some(s.trim_end_matches('`').to_string())),
            None => (c[2].clone(), None),
        };
        args.extend(["--field".into(), field]);
        if let Some(s) = scheme {
            args.extend(["--scheme".into(), s]);
        }
        if c[3] == "0" {
            args.extend(["--heading-check".into(), "0".into()]);
        }
        args.extend(
            ["--target", "10′", "-n", "1000", "--seed", "1", "--date", "2026-12-22", "--json"]
                .iter()
                .map(|s| s.to_string()),
        );
        let v: Value = serde_json::from_str(&run(&args)).unwrap();
        let r = &v["configs"][0];
        let times: Vec<&str> = c[7].trim_end_matches(" min").split(" / ").collect();
        let got = vec![
            as_shown(num(r, "coverage_p90"), &c[5]),
            as_shown(num(r, "within_target"), &c[6]),
            as_shown(num(r, "device_time_s") / 60.0, times[0]),
            as_shown(num(r, "device_time_p90_s") / 60.0, times[1]),
            as_shown(num(r, "device_time_max_s") / 60.0, times[2]),
        ];
        let shown =
            vec![c[5].clone(), c[6].clone(), times[0].into(), times[1].into(), times[2].into()];
        assert_eq!(
            shown,
            got,
            "performance.md's field row {c:?} no longer matches `gyrocompass {}`",
            args.join(" ")
        );
    }
}
