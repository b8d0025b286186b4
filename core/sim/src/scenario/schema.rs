//! The dotted keys the scenario schema knows, taken from the types themselves (a scenario
//! with every default, serialized), so overrides of settings absent from a file are accepted.

use std::collections::BTreeSet;

use super::{
    CompatParams, EvaluationParams, InitialPositions, MapParams, NoiseParams, RngKind, Scenario,
    SensorParams, SourceMap, TerrainParams, UnitParams,
};
use crate::motion::params::{MotionModelKind, MotionParams};

/// Every table and value key of the schema, dotted (`map.shill.dim`), without array indices.
pub(crate) fn known_keys() -> BTreeSet<String> {
    let mut keys = BTreeSet::new();
    let initials = [
        InitialPositions::Grid {
            columns: 1,
            spacing_m: 1.0,
            origin_m: [0.0; 3],
        },
        InitialPositions::Formula {
            x: "0".into(),
            y: "0".into(),
            z: "0".into(),
        },
        InitialPositions::Uniform {
            min_m: [0.0; 3],
            max_m: [1.0; 3],
        },
        InitialPositions::Explicit {
            positions_m: vec![[0.0; 3]],
        },
    ];
    for initial in initials {
        let scenario = Scenario {
            name: String::new(),
            number: 1,
            time_max: 1.0,
            sample_time_motion: 1.0,
            sample_time_control_upper: 1.0,
            sample_time_control_bottom: 1.0,
            time_interval_save: 1.0,
            seed: 0,
            rng: RngKind::default(),
            motion_model_type: MotionModelKind::default(),
            swarm_algorithm_type: String::new(),
            evaluation_metric_type: String::new(),
            initial,
            noise: NoiseParams::default(),
            swarm: Default::default(),
            evaluation: EvaluationParams::default(),
            motion: MotionParams::default(),
            // Every optional terrain key set, so that all of them are known.
            map: MapParams {
                terrain: Some(TerrainParams {
                    png: Some("terrain.png".into()),
                    builtin: Some("canyon".into()),
                    rows: Some(1),
                    cols: Some(1),
                    position_m: [0.0; 3],
                    scale: [1.0; 3],
                }),
                ..MapParams::default()
            },
            sensor: SensorParams::default(),
            // Every optional unit key set, so that all of them are known.
            unit: UnitParams {
                a_max_mps2: Some(1.0),
                tau_v_s: Some(1.0),
                ..UnitParams::default()
            },
            compat: CompatParams::default(),
            origin: SourceMap::default(),
        };
        let table = toml::Table::try_from(&scenario).expect("the schema serializes");
        flatten(&table, "", &mut keys);
    }
    keys
}

fn flatten(t: &toml::Table, prefix: &str, out: &mut BTreeSet<String>) {
    for (k, v) in t {
        let key = if prefix.is_empty() {
            k.clone()
        } else {
            format!("{prefix}.{k}")
        };
        if let toml::Value::Table(inner) = v {
            flatten(inner, &key, out);
        }
        out.insert(key);
    }
}
