use coflyers_lab::orientation::{quat_from_yaw_roll_pitch, rotate};

type Mat = [[f64; 3]; 3];

fn matmul(a: Mat, b: Mat) -> Mat {
    std::array::from_fn(|i| std::array::from_fn(|j| (0..3).map(|k| a[i][k] * b[k][j]).sum()))
}

fn rz(a: f64) -> Mat {
    let (s, c) = a.sin_cos();
    [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]
}

fn rx(a: f64) -> Mat {
    let (s, c) = a.sin_cos();
    [[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]]
}

fn ry(a: f64) -> Mat {
    let (s, c) = a.sin_cos();
    [[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]]
}

#[test]
fn quaternion_matches_rz_rx_ry() {
    let angles = [
        (0.3, -0.2, 0.7),
        (2.5, 0.4, -1.1),
        (-3.0, 1.2, 0.05),
        (1.0, 0.0, 0.0),
        (0.0, 0.0, 1.3),
    ];
    for (yaw, roll, pitch) in angles {
        let q = quat_from_yaw_roll_pitch(yaw, roll, pitch);
        let norm: f64 = q.iter().map(|c| c * c).sum();
        assert!((norm - 1.0).abs() < 1e-12);
        let r = matmul(matmul(rz(yaw), rx(roll)), ry(pitch));
        for axis in 0..3 {
            let mut e = [0.0; 3];
            e[axis] = 1.0;
            let v = rotate(q, e);
            for i in 0..3 {
                assert!(
                    (v[i] - r[i][axis]).abs() < 1e-12,
                    "{yaw} {roll} {pitch}: {v:?} vs column {axis}"
                );
            }
        }
    }
}

#[test]
fn zero_attitude_is_identity_and_yaw_is_about_z() {
    assert_eq!(
        quat_from_yaw_roll_pitch(0.0, 0.0, 0.0),
        [0.0, 0.0, 0.0, 1.0]
    );
    let q = quat_from_yaw_roll_pitch(std::f64::consts::FRAC_PI_2, 0.0, 0.0);
    let v = rotate(q, [1.0, 0.0, 0.0]);
    assert!((v[0]).abs() < 1e-12 && (v[1] - 1.0).abs() < 1e-12 && v[2].abs() < 1e-12);
}
