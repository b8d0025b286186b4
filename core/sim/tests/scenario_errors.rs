//! Every loading error names the file, the line and the dotted key.

use std::path::Path;

use coflyers_sim::scenario::{ConfigError, Override, load_file, load_str};

/// A minimal valid scenario; line numbers below are counted in it (1-based).
const BASE: &str = r#"name = "t"
number = 4
time_max = 10
sample_time_motion = 0.01
sample_time_control_upper = 0.1
sample_time_control_bottom = 0.01
motion_model_type = "point_mass"
swarm_algorithm_type = "vasarhelyi"
evaluation_metric_type = "evaluation_0"

[initial]
kind = "grid"
columns = 2
spacing_m = 1.0
origin_m = [0, 0, 1]

[swarm.vasarhelyi]
v_flock = 0.2
v_max = "=1.2 * swarm.vasarhelyi.v_flock"

[map]
x_range = [-5, 5]
"#;

/// `BASE` with line `line` (1-based) replaced by `with`.
fn edit(line: usize, with: &str) -> String {
    let mut lines: Vec<&str> = BASE.lines().collect();
    lines[line - 1] = with;
    lines.join("\n") + "\n"
}

fn err(text: &str) -> String {
    load_str(text, Some(Path::new("configs/x.toml")), &[])
        .unwrap_err()
        .to_string()
}

#[test]
fn base_is_valid() {
    let s = load_str(BASE, Some(Path::new("configs/x.toml")), &[]).unwrap();
    assert_eq!(s.swarm["vasarhelyi"]["v_max"], 1.2 * 0.2);
    assert_eq!(s.origin.lines["swarm.vasarhelyi.v_max"], 19);
}

#[test]
fn unknown_key() {
    assert_eq!(
        err(&edit(14, "spacing = 1.0")),
        "configs/x.toml:14: initial.spacing: unknown key (expected one of `columns`, `spacing_m`, `origin_m`)"
    );
    let e = err(&edit(22, "x_rnage = [-5, 5]"));
    assert!(
        e.starts_with("configs/x.toml:22: map.x_rnage: unknown key (expected one of `activate`"),
        "{e}"
    );
    let e = err(&edit(2, "numbr = 4"));
    assert!(e.starts_with("configs/x.toml:2: numbr: unknown key"), "{e}");
}

#[test]
fn wrong_type() {
    assert_eq!(
        err(&edit(3, "time_max = \"ten\"")),
        "configs/x.toml:3: time_max: expected a number, found a string \"ten\""
    );
    assert_eq!(
        err(&edit(18, "v_flock = true")),
        "configs/x.toml:19: swarm.vasarhelyi.v_max: bad expression `=1.2 * swarm.vasarhelyi.v_flock`: \
         `swarm.vasarhelyi.v_flock` is a boolean, not a number or an array of numbers"
    );
    assert_eq!(
        err(&(BASE.to_string() + "[swarm.other]\nr = \"far\"\n")),
        "configs/x.toml:24: swarm.other.r: expected a number, found a string \"far\""
    );
    assert_eq!(
        err(&edit(2, "number = 4.5")),
        "configs/x.toml:2: number: expected a non-negative integer, found a float 4.5"
    );
    assert_eq!(
        err(&edit(2, "number = -4")),
        "configs/x.toml:2: number: expected a non-negative integer, found an integer -4"
    );
    let e = err(&edit(22, "x_range = [-5, \"5\"]"));
    assert_eq!(
        e,
        "configs/x.toml:22: map.x_range[1]: expected a number, found a string \"5\""
    );
    // Inside `initial` (an internally tagged enum) the field is found by its value's type.
    assert_eq!(
        err(&edit(14, "spacing_m = \"wide\"")),
        "configs/x.toml:14: initial.spacing_m: expected a number, found a string \"wide\""
    );
    let e = err(&edit(7, "motion_model_type = \"helicopter\""));
    assert!(
        e.starts_with("configs/x.toml:7: motion_model_type: unknown value `helicopter`"),
        "{e}"
    );
    let e = err(&edit(12, "kind = \"spiral\""));
    assert!(
        e.starts_with("configs/x.toml:12: initial.kind: unknown value `spiral`"),
        "{e}"
    );
}

#[test]
fn missing_key() {
    assert_eq!(
        err(&edit(3, "")),
        "configs/x.toml: time_max: missing required key"
    );
    assert_eq!(
        err(&edit(13, "")),
        "configs/x.toml:11: initial.columns: missing required key"
    );
}

#[test]
fn invalid_values() {
    assert_eq!(
        err(&edit(4, "sample_time_motion = -0.01")),
        "configs/x.toml:4: sample_time_motion: must be greater than 0, found -0.01"
    );
    assert_eq!(
        err(&edit(2, "number = 0")),
        "configs/x.toml:2: number: the number of agents must be at least 1"
    );
    assert_eq!(
        err(&edit(3, "time_max = 0")),
        "configs/x.toml:3: time_max: must be greater than 0, found 0"
    );
    assert_eq!(
        err(&edit(22, "x_range = [5, -5]")),
        "configs/x.toml:22: map.x_range: the minimum must be below the maximum, found [5, -5]"
    );
    assert_eq!(
        err(&edit(13, "columns = 0")),
        "configs/x.toml:13: initial.columns: must be at least 1"
    );
    assert_eq!(
        err(&edit(18, "v_flock = inf")),
        "configs/x.toml:18: swarm.vasarhelyi.v_flock: must be a finite number, found inf"
    );
    let e = err(&edit(19, "v_max = \"=1 / 0\""));
    assert_eq!(
        e,
        "configs/x.toml:19: swarm.vasarhelyi.v_max: must be a finite number, found inf"
    );
    let text = BASE.to_string() + "[map.shill]\ndim = 4\n";
    assert_eq!(
        err(&text),
        "configs/x.toml:24: map.shill.dim: must be 2 or 3, found 4"
    );
    let text = BASE.to_string() + "[map.shill]\nspacing_m = 0\n";
    assert_eq!(
        err(&text),
        "configs/x.toml:24: map.shill.spacing_m: must be greater than 0, found 0"
    );
}

#[test]
fn explicit_and_uniform_positions_are_checked() {
    let text = BASE.replace(
        "kind = \"grid\"\ncolumns = 2\nspacing_m = 1.0\norigin_m = [0, 0, 1]",
        "kind = \"explicit\"\npositions_m = [[0, 0, 0],\n  [1, 0, 0]]\n\n",
    );
    assert_eq!(
        err(&text),
        "configs/x.toml:13: initial.positions_m: 2 positions for 4 agents (`number`)"
    );
    let text = BASE.replace(
        "kind = \"grid\"\ncolumns = 2\nspacing_m = 1.0\norigin_m = [0, 0, 1]",
        "kind = \"uniform\"\nmin_m = [0, 0, 2]\nmax_m = [1, 1, 1]\n",
    );
    assert_eq!(
        err(&text),
        "configs/x.toml:13: initial.min_m[2]: the minimum 2 is above the maximum 1"
    );
}

#[test]
fn expression_cycle() {
    let text = edit(18, "v_flock = \"=swarm.vasarhelyi.v_max / 1.2\"");
    assert_eq!(
        err(&text),
        "configs/x.toml:18: swarm.vasarhelyi.v_flock: expressions form a cycle: \
         swarm.vasarhelyi.v_flock -> swarm.vasarhelyi.v_max -> swarm.vasarhelyi.v_flock"
    );
    let e = err(&edit(3, "time_max = \"=time_max\""));
    assert_eq!(
        e,
        "configs/x.toml:3: time_max: expressions form a cycle: time_max -> time_max"
    );
}

#[test]
fn unknown_reference() {
    let e = err(&edit(19, "v_max = \"=1.2 * swarm.vasarhelyi.v_flok\""));
    assert_eq!(
        e,
        "configs/x.toml:19: swarm.vasarhelyi.v_max: bad expression `=1.2 * swarm.vasarhelyi.v_flok`: \
         unknown reference `swarm.vasarhelyi.v_flok`"
    );
    let e = err(&edit(3, "time_max = \"=map.x_range[2]\""));
    assert_eq!(
        e,
        "configs/x.toml:3: time_max: bad expression `=map.x_range[2]`: index 2 out of range for `map.x_range` (2 elements)"
    );
    let e = err(&edit(3, "time_max = \"=name\""));
    assert!(
        e.ends_with("`name` is a string, not a number or an array of numbers"),
        "{e}"
    );
    let e = err(&edit(3, "time_max = \"=2 *\""));
    assert_eq!(
        e,
        "configs/x.toml:3: time_max: bad expression `=2 *`: at column 4: unexpected end of expression"
    );
}

#[test]
fn formula_errors_name_the_axis() {
    let text = BASE.replace(
        "kind = \"grid\"\ncolumns = 2\nspacing_m = 1.0\norigin_m = [0, 0, 1]",
        "kind = \"formula\"\nx = \"k * 2\"\ny = \"k + map.y_range[0]\"\nz = \"1\"",
    );
    // The default map has y_range, so this loads; a bad reference does not.
    let s = load_str(&text, None, &[]).unwrap();
    assert_eq!(
        s.initial_positions(&mut || 0.0).unwrap()[3],
        [6.0, -12.0, 1.0]
    );
    let bad = text.replace("map.y_range[0]", "map.w_range[0]");
    assert_eq!(
        err(&bad),
        "configs/x.toml:14: initial.y: bad expression `k + map.w_range[0]`: unknown reference `map.w_range`"
    );
}

#[test]
fn toml_syntax_error() {
    let e = err(&edit(18, "v_flock = = 0.2"));
    assert!(
        e.starts_with("configs/x.toml:18:11: TOML syntax error: "),
        "{e}"
    );
    let e = err(&edit(17, "[swarm.vasarhelyi"));
    assert!(e.starts_with("configs/x.toml:17:"), "{e}");
}

#[test]
fn errors_of_overridden_values_name_the_override() {
    let o = [Override::parse("time_max=ten").unwrap()];
    let e = load_str(BASE, Some(Path::new("configs/x.toml")), &o)
        .unwrap_err()
        .to_string();
    assert_eq!(
        e,
        "--set: time_max: expected a number, found a string \"ten\""
    );
    // The derived value is still placed in the file.
    let o = [Override::parse("swarm.vasarhelyi.v_flock=\"=1 +\"").unwrap()];
    let e = load_str(BASE, Some(Path::new("configs/x.toml")), &o)
        .unwrap_err()
        .to_string();
    assert!(
        e.starts_with("--set: swarm.vasarhelyi.v_flock: bad expression `=1 +`"),
        "{e}"
    );
}

#[test]
fn io_error_names_the_file() {
    let e = load_file(Path::new("configs/does_not_exist.toml"), &[]).unwrap_err();
    assert!(matches!(e, ConfigError::Io { .. }));
    assert!(
        e.to_string()
            .starts_with("configs/does_not_exist.toml: cannot read the scenario: "),
        "{e}"
    );
}

/// Hostile values (issue 16): every one is an error naming the file, line and key, before
/// anything is allocated or looped over by its size.
mod hostile {
    use super::{BASE, edit, err};
    use coflyers_sim::scenario::{MAX_EXPRESSION_DEPTH, load_str};
    use std::path::Path;

    #[test]
    fn a_huge_agent_count_is_refused_before_allocating() {
        for n in ["1000000000", "9223372036854775807"] {
            assert_eq!(
                err(&edit(2, &format!("number = {n}"))),
                format!("configs/x.toml:2: number: {n} agents, above the limit of 100000")
            );
        }
        // A float is not a count.
        let e = err(&edit(2, "number = 1e9"));
        assert!(e.starts_with("configs/x.toml:2: number: expected"), "{e}");
    }

    #[test]
    fn step_counts_are_bounded() {
        let e = err(&edit(3, "time_max = 1e300"));
        assert!(
            e.starts_with("configs/x.toml:3: time_max: 1e300 s in steps of sample_time_motion = 0.01 s is 1.000e302 motion steps, above the limit of 5e7"),
            "{e}"
        );
        let e = err(&edit(4, "sample_time_motion = 1e-300"));
        assert!(
            e.starts_with(
                "configs/x.toml:3: time_max: 10 s in steps of sample_time_motion = 1e-300 s"
            ),
            "{e}"
        );
        // Fewer than one step: the run would report F for no flight at all.
        assert_eq!(
            err(&edit(3, "time_max = 0.005")),
            "configs/x.toml:3: time_max: 0.005 s is shorter than one motion step \
             (sample_time_motion = 0.01 s): the run would take no step"
        );
        // Recording every step of 1e5 agents for 10 s: 1e8 states.
        let text =
            edit(2, "number = 100000").replace("[initial]", "time_interval_save = 0.01\n[initial]");
        let e = err(&text);
        assert!(
            e.contains(": time_interval_save: 100000 agents × 1002 recorded frames"),
            "{e}"
        );
    }

    #[test]
    fn control_periods_must_be_whole_motion_steps() {
        assert_eq!(
            err(&edit(5, "sample_time_control_upper = 0.105")),
            "configs/x.toml:5: sample_time_control_upper: 0.105 s is not a whole number of motion \
             steps (sample_time_motion = 0.01 s): use 0.1 or 0.11"
        );
        assert_eq!(
            err(&edit(6, "sample_time_control_bottom = 0.004")),
            "configs/x.toml:6: sample_time_control_bottom: 0.004 s is not a whole number of motion \
             steps (sample_time_motion = 0.01 s): use 0.01"
        );
        // Rounding noise of a computed period is not a different period.
        let ok = edit(5, "sample_time_control_upper = \"=0.1 * 3\"");
        load_str(&ok, None, &[]).unwrap();
    }

    #[test]
    fn physical_parameters_must_be_physical() {
        let text = BASE.to_string() + "[motion.quadcopter]\nmass = -1\n";
        assert_eq!(
            err(&text),
            "configs/x.toml:24: motion.quadcopter.mass: must be greater than 0, found -1"
        );
        let text = BASE.to_string() + "[motion.point_mass]\nT_v = 0\n";
        assert_eq!(
            err(&text),
            "configs/x.toml:24: motion.point_mass.T_v: must be greater than 0, found 0"
        );
        let text = BASE.to_string() + "[motion.point_mass]\nv_max = -1.5\n";
        assert_eq!(
            err(&text),
            "configs/x.toml:24: motion.point_mass.v_max: must not be negative, found -1.5"
        );
    }

    #[test]
    fn huge_initial_positions_are_refused() {
        assert_eq!(
            err(&edit(15, "origin_m = [1e21, 0, 1]")),
            "configs/x.toml:11: initial: agent 0: 1e21 m is beyond the limit of ±1e7 m"
        );
        let explicit = BASE.replace(
            "kind = \"grid\"\ncolumns = 2\nspacing_m = 1.0\norigin_m = [0, 0, 1]",
            "kind = \"explicit\"\npositions_m = [[0, 0, 1], [1, 0, 1],\n  [2, 0, 1e21], [3, 0, 1]]",
        );
        assert_eq!(
            err(&explicit),
            "configs/x.toml:14: initial.positions_m[2][2]: agent 2: 1e21 m is beyond the limit of ±1e7 m"
        );
        let formula = BASE.replace(
            "kind = \"grid\"\ncolumns = 2\nspacing_m = 1.0\norigin_m = [0, 0, 1]",
            "kind = \"formula\"\nx = \"=k * 1e20\"\ny = \"=0\"\nz = \"=1\"",
        );
        assert_eq!(
            err(&formula),
            "configs/x.toml:13: initial.x: agent 1: 1e20 m is beyond the limit of ±1e7 m"
        );
        let uniform = BASE.replace(
            "kind = \"grid\"\ncolumns = 2\nspacing_m = 1.0\norigin_m = [0, 0, 1]",
            "kind = \"uniform\"\nmin_m = [0, 0, 0]\nmax_m = [1, 1e300, 1]",
        );
        assert_eq!(
            err(&uniform),
            "configs/x.toml:14: initial.max_m[1]: 1e300 m is beyond the limit of ±1e7 m"
        );
    }

    #[test]
    fn deep_expressions_are_an_error_not_a_stack_overflow() {
        let parens = format!(
            "v_max = \"={}1{}\"",
            "(".repeat(100_000),
            ")".repeat(100_000)
        );
        let minus = format!("v_max = \"={}1\"", "-".repeat(200_000));
        let power = format!("v_max = \"=2^{}1\"", "-".repeat(200_000));
        for text in [parens, minus, power] {
            let e = err(&edit(19, &text));
            assert!(
                e.starts_with("configs/x.toml:19: swarm.vasarhelyi.v_max: bad expression"),
                "{}",
                &e[..80]
            );
            assert!(
                e.ends_with(&format!("nested deeper than {MAX_EXPRESSION_DEPTH} levels")),
                "{}",
                &e[e.len() - 80..]
            );
        }
        // The limit leaves room for any real expression.
        let deep = format!("v_max = \"={}0.3{}\"", "(".repeat(100), ")".repeat(100));
        let s = load_str(&edit(19, &deep), None, &[]).unwrap();
        assert_eq!(s.swarm["vasarhelyi"]["v_max"], 0.3);
    }

    #[test]
    fn a_huge_one_line_array_keeps_no_line_per_element() {
        // 100k positions on one line: loading is linear and the source map does not hold a key
        // per number (the probe's 20 MB array took 1.8 GB).
        let n = 100_000;
        let row: Vec<String> = (0..n).map(|k| format!("[{k}, 0, 1]")).collect();
        let text = BASE
            .replace("number = 4", &format!("number = {n}"))
            .replace(
                "kind = \"grid\"\ncolumns = 2\nspacing_m = 1.0\norigin_m = [0, 0, 1]",
                &format!("kind = \"explicit\"\npositions_m = [{}]", row.join(", ")),
            )
            .replace("time_max = 10", "time_max = 0.1");
        let s = load_str(&text, Some(Path::new("big.toml")), &[]).unwrap();
        assert_eq!(s.number, n);
        assert!(s.origin.lines.len() < 40, "{} keys", s.origin.lines.len());
        assert_eq!(
            s.origin.describe("initial.positions_m[99999][2]"),
            "big.toml:13: initial.positions_m[99999][2]"
        );
        // A bad element still names its index and line.
        let bad = text.replacen("[7, 0, 1]", "[7, 0, nan]", 1);
        assert_eq!(
            err(&bad),
            "configs/x.toml:13: initial.positions_m[7][2]: must be a finite number, found NaN"
        );
    }

    /// `cargo nextest run -p coflyers-sim --run-ignored only big_toml_peak_rss`: the peak RSS
    /// of loading a 20 MB one-line array (printed, not asserted; 1.8 GB before).
    #[test]
    #[ignore = "benchmark: prints the peak RSS"]
    fn big_toml_peak_rss() {
        let n = 100_000;
        let row: Vec<String> = (0..n)
            .map(|k| format!("[{}.125, -{}.0625, 1.5]", k, k % 977))
            .collect();
        let mut positions = row.join(", ");
        // Pad to 20 MB with a second, unused array of the same kind in a plugin table.
        let filler: Vec<String> = (0..(20_000_000 - positions.len()) / 8)
            .map(|k| format!("{}", 1_000_000 + k % 8_999_999))
            .collect();
        positions.push_str("]\n[swarm.filler]\nx = [");
        positions.push_str(&filler.join(","));
        let text = BASE
            .replace("number = 4", &format!("number = {n}"))
            .replace(
                "kind = \"grid\"\ncolumns = 2\nspacing_m = 1.0\norigin_m = [0, 0, 1]",
                &format!("kind = \"explicit\"\npositions_m = [{positions}]"),
            )
            .replace("time_max = 10", "time_max = 0.1");
        let t0 = std::time::Instant::now();
        let r = load_str(&text, Some(Path::new("big.toml")), &[]);
        let status = std::fs::read_to_string("/proc/self/status").unwrap();
        let hwm = status
            .lines()
            .find(|l| l.starts_with("VmHWM"))
            .unwrap_or("?");
        println!(
            "{} MB of TOML loaded in {:.2} s ({}), peak {hwm}",
            text.len() / 1_000_000,
            t0.elapsed().as_secs_f64(),
            match r {
                Ok(_) => "loaded".to_string(),
                Err(e) => format!("refused: {}", &e.to_string()[..60.min(e.to_string().len())]),
            }
        );
    }
}
