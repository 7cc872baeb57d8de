//! Camera trajectories in the layouts visual-odometry tools read: both camera to world, world
//! the body-fixed frame, the camera frame OpenCV's (x right, y down, z along the boresight), as
//! in EuRoC's and KITTI's camera conventions.
//!
//! - `poses.csv`: EuRoC's ground-truth CSV, `#timestamp [ns],p_RS_R_x [m],p_RS_R_y [m],
//!   p_RS_R_z [m],q_RS_w [],q_RS_x [],q_RS_y [],q_RS_z []`: the camera centre and the rotation
//!   camera -> world (Hamilton, scalar first, w >= 0); the timestamp is ns past J2000 TDB
//!   (the frame's `time`), or the frame id in seconds when the trajectory had no time.
//! - `poses.txt`: KITTI odometry's layout, one line per image, the 3 x 4 matrix [R | C]
//!   (camera -> world) row major; unlike KITTI's own files the world is the body frame, not
//!   the first camera (trajectory tools align either). `times.txt`: seconds, one per line,
//!   as KITTI's (past J2000 TDB, or the frame id).

use glam::DMat3;

use super::{Frame, Unit, num};
use crate::geometry::frames::quat_to_wxyz;

fn seconds(f: &Frame) -> f64 {
    f.et_s.unwrap_or(f.frame as f64)
}

pub fn euroc_csv(frames: &[&Frame], unit: Unit) -> Vec<u8> {
    let u = unit.symbol();
    let mut s = format!(
        "#timestamp [ns],p_RS_R_x [{u}],p_RS_R_y [{u}],p_RS_R_z [{u}],q_RS_w [],q_RS_x [],q_RS_y [],q_RS_z []\n"
    );
    for f in frames {
        let p = f.cam_body_km * unit.per_km();
        let [w, x, y, z] = quat_to_wxyz(f.cam_from_body.inverse());
        let ns = (seconds(f) * 1e9).round() as i64;
        s += &format!("{ns},{},{},{},{},{},{},{}\n", num(p.x), num(p.y), num(p.z), num(w), num(x), num(y), num(z));
    }
    s.into_bytes()
}

pub fn kitti_txt(frames: &[&Frame], unit: Unit) -> Vec<u8> {
    let mut s = String::new();
    for f in frames {
        let r = DMat3::from_quat(f.cam_from_body.inverse());
        let c = f.cam_body_km * unit.per_km();
        let row = |i: usize| [r.col(0)[i], r.col(1)[i], r.col(2)[i], c[i]];
        let cells: Vec<String> = (0..3).flat_map(row).map(|v| format!("{v:e}")).collect();
        s += &cells.join(" ");
        s.push('\n');
    }
    s.into_bytes()
}

pub fn times_txt(frames: &[&Frame]) -> Vec<u8> {
    frames.iter().map(|f| format!("{:e}\n", seconds(f))).collect::<String>().into_bytes()
}
