mod common;

use coflyers_lab::{LabError, metrics_csv, trajectory_csv};

fn read_csv(path: &std::path::Path) -> (Vec<String>, Vec<Vec<String>>) {
    let mut r = csv::Reader::from_path(path).unwrap();
    let header = r.headers().unwrap().iter().map(str::to_owned).collect();
    let rows = r
        .records()
        .map(|rec| rec.unwrap().iter().map(str::to_owned).collect())
        .collect();
    (header, rows)
}

fn f(s: &str) -> f64 {
    s.parse().unwrap()
}

#[test]
fn trajectory_rows_round_trip_exactly() {
    let mut t = common::circles(3, 25);
    // Awkward floats must survive bit for bit.
    t.states[4].position_m = [0.1 + 0.2, 1e-300, -0.0];
    t.states[5].velocity_mps = [f64::MAX, f64::MIN_POSITIVE, 123_456_789.123_456_79];
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join(trajectory_csv::FILE_NAME);
    trajectory_csv::write(&path, &t).unwrap();

    let (header, rows) = read_csv(&path);
    assert_eq!(header, trajectory_csv::HEADER);
    assert_eq!(rows.len(), 3 * 25);
    for (r, row) in rows.iter().enumerate() {
        let (m, i) = (r / 3, r % 3);
        let a = &t.frame(m)[i];
        assert_eq!(row[0].parse::<usize>().unwrap(), m);
        assert_eq!(f(&row[1]).to_bits(), t.times_s[m].to_bits());
        assert_eq!(row[2].parse::<u32>().unwrap(), a.id);
        let expected = [
            a.position_m,
            a.velocity_mps,
            a.acceleration_mps2,
            a.attitude_rad,
        ];
        for (k, v) in expected.iter().flatten().enumerate() {
            assert_eq!(
                f(&row[3 + k]).to_bits(),
                v.to_bits(),
                "row {r} column {}",
                header[3 + k]
            );
        }
    }
    assert_eq!(common::dir_entries(dir.path()), [trajectory_csv::FILE_NAME]);
}

#[test]
fn inconsistent_trajectory_is_rejected_without_a_file() {
    let mut t = common::circles(3, 4);
    t.states.pop();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join(trajectory_csv::FILE_NAME);
    let err = trajectory_csv::write(&path, &t).unwrap_err();
    assert!(matches!(err, LabError::InvalidInput(_)), "{err}");
    assert!(common::dir_entries(dir.path()).is_empty());
}

#[test]
fn metrics_rows_round_trip_exactly() {
    let mut m = common::metrics(41);
    m.values[7] = f64::NAN;
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join(metrics_csv::FILE_NAME);
    metrics_csv::write(&path, &m).unwrap();

    let (header, rows) = read_csv(&path);
    assert_eq!(header, ["step", "t_s", "phi_vel", "phi_corr", "min_dist_m"]);
    assert_eq!(rows.len(), 41);
    for (k, row) in rows.iter().enumerate() {
        assert_eq!(row[0].parse::<usize>().unwrap(), k);
        assert_eq!(f(&row[1]).to_bits(), m.times_s[k].to_bits());
        for (j, v) in m.row(k).iter().enumerate() {
            let got = f(&row[2 + j]);
            assert!(
                got.to_bits() == v.to_bits() || (got.is_nan() && v.is_nan()),
                "step {k} metric {j}"
            );
        }
    }
    assert!(f(&rows[2][3]).is_nan());
}

#[test]
fn metric_names_needing_quotes_are_quoted() {
    let mut m = common::metrics(2);
    m.names[0] = "speed, mean".to_owned();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join(metrics_csv::FILE_NAME);
    metrics_csv::write(&path, &m).unwrap();
    let (header, rows) = read_csv(&path);
    assert_eq!(header[2], "speed, mean");
    assert_eq!(rows[1].len(), 5);
}

#[test]
fn rewriting_replaces_the_file_and_leaves_no_temporaries() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join(metrics_csv::FILE_NAME);
    metrics_csv::write(&path, &common::metrics(10)).unwrap();
    metrics_csv::write(&path, &common::metrics(3)).unwrap();
    assert_eq!(read_csv(&path).1.len(), 3);
    assert_eq!(common::dir_entries(dir.path()), [metrics_csv::FILE_NAME]);
}
