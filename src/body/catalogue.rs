//! craters.csv and boulders.csv: every feature placed, in the body frame, km (the contract's
//! columns first, then ours). Floats in Rust's shortest round-trip form.

use super::boulders::Boulder;
use super::craters::Crater;
use crate::geometry::frames::quat_to_wxyz;

fn write(header: &[&str], rows: impl Iterator<Item = Vec<String>>) -> Vec<u8> {
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record(header).expect("memory");
    for r in rows {
        w.write_record(&r).expect("memory");
    }
    w.into_inner().expect("memory")
}

/// `id, x, y, z` (centre on the pre-crater surface), `nx, ny, nz` (local up), `diameter_km`,
/// `depth_km` (floor below the pre-crater surface), then `rim_km`, `population`.
pub fn craters_csv(craters: &[Crater]) -> Vec<u8> {
    write(
        &["id", "x", "y", "z", "nx", "ny", "nz", "diameter_km", "depth_km", "rim_km", "population"],
        craters.iter().map(|c| {
            let mut r = vec![c.id.to_string()];
            r.extend(c.centre.to_array().iter().chain(c.normal.to_array().iter()).map(|v| v.to_string()));
            r.extend([
                c.diameter_km.to_string(),
                c.depth_km.to_string(),
                c.rim_km.to_string(),
                c.population.to_string(),
            ]);
            r
        }),
    )
}

/// `id, x, y, z` (centre of the base on the surface), `size_km` (longest axis), `class`,
/// `prototype` (index into prototypes/: the rocks at full detail, then the same rocks coarse),
/// `q_w..q_z` (prototype frame to body frame), then the local up `ux, uy, uz` and the
/// prototype origin `tx, ty, tz`: p_body = q (size_km p_proto) q* + t; and, when the boulders'
/// albedo spreads (`body.albedo.boulder_sigma` > 0), `albedo_factor`, the factor on the law's
/// albedo (without a spread the column is left out, so the file stays as it was).
pub fn boulders_csv(boulders: &[Boulder]) -> Vec<u8> {
    let spread = boulders.iter().any(|b| b.albedo != 1.0);
    let mut header = vec![
        "id",
        "x",
        "y",
        "z",
        "size_km",
        "class",
        "prototype",
        "q_w",
        "q_x",
        "q_y",
        "q_z",
        "ux",
        "uy",
        "uz",
        "tx",
        "ty",
        "tz",
    ];
    if spread {
        header.push("albedo_factor");
    }
    write(
        &header,
        boulders.iter().map(|b| {
            let mut r = vec![b.id.to_string()];
            r.extend(b.base.to_array().iter().map(|v| v.to_string()));
            r.extend([b.size_km.to_string(), b.class.name().to_string(), b.prototype.to_string()]);
            r.extend(quat_to_wxyz(b.rotation.as_dquat()).iter().map(|v| (*v as f32).to_string()));
            r.extend(b.up.to_array().iter().chain(b.translation.to_array().iter()).map(|v| v.to_string()));
            if spread {
                r.push(b.albedo.to_string());
            }
            r
        }),
    )
}
