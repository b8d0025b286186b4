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
