//! Malformed XML: every error names the file, the line and the element, and says what failed.

use coflyers_sim::import::{ImportError, ImportOptions, import_str};

/// A minimal importable file; `{extra}` is replaced by extra global elements at line 12.
const BASE: &str = r#"<CoFlyers>
    <number value="4"/>
    <time_max value="10"/>
    <sample_time_motion value="0.1"/>
    <sample_time_control_upper value="0.1"/>
    <sample_time_control_bottom value="0.1"/>
    <motion_model_type value="'point_mass'"/>
    <swarm_algorithm_type value="'Vasarhelyi'"/>
    <evaluation_metric_type value="'evaluation_0'"/>
    <position__ value="[0:CoFlyers.number-1; zeros(1,CoFlyers.number); ones(1,CoFlyers.number)]"/>
    <swarm><Vasarhelyi><v_flock value="0.2"/></Vasarhelyi></swarm>
{extra}
    <evaluation><evaluation_0><v_flock value="CoFlyers.swarm.Vasarhelyi.v_flock"/></evaluation_0></evaluation>
    <motion><point_mass><v_max value="1.5"/></point_mass></motion>
    <map><x_range value="-5;5"/></map>
</CoFlyers>
"#;

fn with(extra: &str) -> String {
    BASE.replace("{extra}", extra)
}

fn err(text: &str) -> String {
    match import_str(text, "bad.xml", &ImportOptions::default()) {
        Ok(_) => panic!("imported:\n{text}"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn the_base_imports() {
    let i = import_str(&with(""), "bad.xml", &ImportOptions::default()).unwrap();
    assert_eq!(i.scenario.number, 4);
    assert_eq!(i.scenario.swarm["vasarhelyi"]["v_flock"], 0.2);
    assert_eq!(i.scenario.evaluation.evaluation_0.v_flock, 0.2);
    assert!(!i.scenario.map.shill.activate);
}

#[test]
fn bad_expression() {
    let e = err(&with(r#"    <swarm_x><a value="1 + * 2"/></swarm_x>"#));
    assert_eq!(
        e,
        "bad.xml:12: <CoFlyers.swarm_x.a>: bad expression `1 + * 2`: at column 5: unexpected `*`"
    );
    let e = err(&with(r#"    <b value="'unterminated"/>"#));
    assert!(
        e.starts_with("bad.xml:12: <CoFlyers.b>: bad expression"),
        "{e}"
    );
    assert!(e.contains("unterminated string"), "{e}");
    let e = err(&with(r#"    <c value="[1,2] + [1,2,3]"/>"#));
    assert!(
        e.starts_with("bad.xml:12: <CoFlyers.c>: cannot evaluate"),
        "{e}"
    );
    assert!(e.contains("sizes 1×2 and 1×3 do not match"), "{e}");
    let e = err(&with(r#"    <d value="nosuchfunction(2)"/>"#));
    assert!(
        e.contains("<CoFlyers.d>") && e.contains("unknown function `nosuchfunction`"),
        "{e}"
    );
}

#[test]
fn unknown_reference() {
    let e = err(&with(
        r#"    <extra><a value="CoFlyers.swarm.Vasarhelyi.nope * 2"/></extra>"#,
    ));
    assert_eq!(
        e,
        "bad.xml:12: <CoFlyers.extra.a>: cannot evaluate `CoFlyers.swarm.Vasarhelyi.nope * 2`: \
         unknown reference `CoFlyers.swarm.Vasarhelyi.nope`"
    );
    // A bare word that is no function, variable or file: as `cube.stl` outside a model.
    let e = err(&with(r#"    <b value="cube.stl"/>"#));
    assert!(e.starts_with("bad.xml:12: <CoFlyers.b>:"), "{e}");
    assert!(e.contains("unknown reference `cube.stl`"), "{e}");
}

#[test]
fn cycle() {
    let e = err(&with(
        "    <a value=\"CoFlyers.b + 1\"/>\n    <b value=\"CoFlyers.c * 2\"/>\n    <c value=\"CoFlyers.a\"/>",
    ));
    assert_eq!(
        e,
        "bad.xml:12: <CoFlyers.a>: circular reference: CoFlyers.a → CoFlyers.b → CoFlyers.c → \
         CoFlyers.a (line 12, line 13, line 14)"
    );
    // A value that refers to itself.
    let e = err(&with(r#"    <a value="CoFlyers.a + 1"/>"#));
    assert!(
        e.starts_with("bad.xml:12: <CoFlyers.a>: circular reference"),
        "{e}"
    );
}

#[test]
fn not_well_formed_xml() {
    let e = err(&with("    <a value=\"1\">"));
    assert!(e.starts_with("bad.xml:"), "{e}");
    assert!(e.contains("not well-formed XML"), "{e}");
    let e = err("<Other><number value=\"1\"/></Other>");
    assert_eq!(
        e,
        "bad.xml: the root element is <Other>, expected <CoFlyers>"
    );
}

#[test]
fn wrong_values() {
    let text = with("").replace(
        r#"<position__ value="[0:CoFlyers.number-1; zeros(1,CoFlyers.number); ones(1,CoFlyers.number)]"/>"#,
        r#"<position__ value="zeros(3, CoFlyers.number + 1)"/>"#,
    );
    assert_eq!(
        err(&text),
        "bad.xml:10: <CoFlyers.position__>: the initial positions must be a 3×4 matrix \
         (3 × number), found a 3×5 matrix"
    );
    let text = with("").replace("'Vasarhelyi'", "'Nope'");
    assert_eq!(
        err(&text),
        "bad.xml:8: <CoFlyers.swarm_algorithm_type>: `Nope` is not a submodule of <swarm>, as \
         the original requires"
    );
    let text = with("").replace(r#"    <time_max value="10"/>"#, "");
    assert_eq!(
        err(&text),
        "bad.xml: the required parameter <time_max> is missing"
    );
    let text = with("").replace(r#"<number value="4"/>"#, r#"<number value="0"/>"#);
    assert_eq!(
        err(&text),
        "bad.xml:2: <CoFlyers.number>: must be a positive integer, found 0"
    );
    let text = with("").replace("-5;5", "1;2;3");
    let e = err(&text);
    assert!(
        e.starts_with("bad.xml:15: <CoFlyers.map.x_range>: a range must be"),
        "{e}"
    );
}

#[test]
fn errors_are_typed() {
    match import_str(
        &with(r#"    <a value="1 +"/>"#),
        "f.xml",
        &ImportOptions::default(),
    ) {
        Err(ImportError::Element {
            file,
            line,
            element,
            ..
        }) => {
            assert_eq!(
                (file.as_str(), line, element.as_str()),
                ("f.xml", 12, "CoFlyers.a")
            );
        }
        other => panic!("{other:?}"),
    }
}

/// Hostile files (issue 16): deep nesting is an error naming the place, never a stack
/// overflow, and size costs linear time.
mod hostile {
    use super::{err, with};
    use coflyers_sim::import::{ImportOptions, MAX_XML_DEPTH, import_str};
    use coflyers_sim::scenario::MAX_EXPRESSION_DEPTH;

    #[test]
    fn one_hundred_thousand_nested_elements_are_an_error() {
        let n = 100_000;
        let deep = format!("    <deep>{}{}</deep>", "<a>".repeat(n), "</a>".repeat(n));
        let e = err(&with(&deep));
        let element = format!("CoFlyers.deep{}", ".a".repeat(MAX_XML_DEPTH - 1));
        assert_eq!(
            e,
            format!("bad.xml:12: <{element}>: elements nested deeper than {MAX_XML_DEPTH} levels")
        );
    }

    #[test]
    fn deep_matlab_expressions_are_an_error() {
        for value in [
            format!("{}1{}", "(".repeat(100_000), ")".repeat(100_000)),
            format!("{}1", "-".repeat(200_000)),
            format!("{}1{}", "[".repeat(50_000), "]".repeat(50_000)),
        ] {
            let e = err(&with(&format!("    <bad value=\"{value}\"/>")));
            assert!(
                e.starts_with("bad.xml:12: <CoFlyers.bad>: "),
                "{}",
                &e[..60]
            );
            assert!(
                e.ends_with(&format!("nested deeper than {MAX_EXPRESSION_DEPTH} levels")),
                "{}",
                &e[e.len() - 60..]
            );
        }
    }

    /// `cargo nextest run -p coflyers-sim --run-ignored only import_size_time`: import times
    /// of files with 20k and 80k elements (printed, not asserted; 80k took 15.6 s before).
    #[test]
    #[ignore = "benchmark: prints times"]
    fn import_size_time() {
        for n in [20_000, 80_000] {
            let params: String = (0..n)
                .map(|k| format!("        <p{k} value=\"{k}\"/>\n"))
                .collect();
            let extra = format!("    <extra>\n{params}    </extra>\n");
            let text = with(&extra);
            let t0 = std::time::Instant::now();
            let r = import_str(&text, "big.xml", &ImportOptions::default());
            println!(
                "import of {n} elements ({} bytes): {:.2} s ({})",
                text.len(),
                t0.elapsed().as_secs_f64(),
                if r.is_ok() { "imported" } else { "refused" }
            );
        }
    }
}
