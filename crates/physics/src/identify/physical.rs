//! Physical consistency of a lane's summary estimate: positive mass, and an inertia about
//! the centroid that is positive definite with each principal moment at most the sum of
//! the other two (the triangle inequality). The verdict weighs how far outside an estimate
//! lies against its uncertainty, and a marginal estimate gets the nearest physical body.
//! See docs/design.md section 14.

use super::output::{PARAMETER_NAMES, Physical, SummaryRow, lanes};
use crate::estimate::EstimatorKind;
use crate::model::{InertiaVector, inertia_from_vector, inertia_to_vector, principal_margins};
use nalgebra::{Matrix3, Vector3};

/// Each lane's verdict, as `(method estimator, verdict, notes)`; the notes are the
/// reason and, for a marginal lane, its nearest physical inertia (none for a physical lane).
pub fn lane_notes(rows: &[SummaryRow]) -> Vec<(String, Physical, Vec<String>)> {
    lanes(rows)
        .into_iter()
        .filter_map(|(m, e)| {
            let r = rows.iter().find(|r| r.method == m && r.estimator == e)?;
            let notes = r
                .physical_reason
                .iter()
                .cloned()
                .chain(nearest_text(rows, m, e))
                .collect();
            Some((format!("{} {}", m.name(), e.name()), r.physical, notes))
        })
        .collect()
}

/// For a marginal lane of `rows`: its nearest physical inertia as text
/// (`Ixx 10.02, Ixy 0, ... kg m^2`), else `None`.
fn nearest_text(
    rows: &[SummaryRow],
    method: super::Method,
    estimator: EstimatorKind,
) -> Option<String> {
    let values: Option<Vec<String>> = INERTIA
        .iter()
        .map(|p| {
            rows.iter()
                .find(|r| r.method == method && r.estimator == estimator && r.parameter == *p)
                .and_then(|r| r.nearest_physical)
                .map(|v| format!("{p} {v:.6}"))
        })
        .collect();
    values.map(|v| format!("nearest physical inertia {} kg m^2", v.join(", ")))
}

/// The inertia parameters in `[Ixx, Ixy, Ixz, Iyy, Iyz, Izz]` order.
const INERTIA: [&str; 6] = ["Ixx", "Ixy", "Ixz", "Iyy", "Iyz", "Izz"];

/// A margin up to this fraction of the largest principal moment is rounding, and the lane
/// physical (the tolerance of `model::check_inertia`).
const ROUNDING: f64 = 1e-9;

/// The tensor of `[Ixx, Ixy, Ixz, Iyy, Iyz, Izz]` (the paper's Eq 17 order).
fn tensor(i: &[f64; 6]) -> Matrix3<f64> {
    inertia_from_vector(&InertiaVector::from_column_slice(i))
}

/// `[Ixx, Ixy, Ixz, Iyy, Iyz, Izz]` of a symmetric tensor.
fn entries(m: &Matrix3<f64>) -> [f64; 6] {
    inertia_to_vector(m).into()
}

/// The nearest physical inertia to `i` (`[Ixx, Ixy, Ixz, Iyy, Iyz, Izz]`, kg m^2) in the
/// Frobenius norm, mass and centroid unchanged: its principal axes kept and its principal
/// moments projected onto the physical cone (non-negative, each at most the sum of the
/// other two) by Dykstra's alternating projections. `None` for a non-finite tensor.
pub fn nearest_physical(i: &[f64; 6]) -> Option<[f64; 6]> {
    if !i.iter().all(|x| x.is_finite()) {
        return None;
    }
    let eig = tensor(i).symmetric_eigen();
    let faces: [Vector3<f64>; 6] = [
        Vector3::new(-1.0, 0.0, 0.0),
        Vector3::new(0.0, -1.0, 0.0),
        Vector3::new(0.0, 0.0, -1.0),
        Vector3::new(1.0, -1.0, -1.0),
        Vector3::new(-1.0, 1.0, -1.0),
        Vector3::new(-1.0, -1.0, 1.0),
    ];
    let scale = eig.eigenvalues.amax().max(f64::MIN_POSITIVE);
    let mut x = eig.eigenvalues;
    let mut corrections = [Vector3::zeros(); 6];
    for _ in 0..10_000 {
        let before = x;
        for (a, p) in faces.iter().zip(corrections.iter_mut()) {
            let y = x + *p;
            let excess = a.dot(&y);
            x = if excess > 0.0 {
                y - a * (excess / a.norm_squared())
            } else {
                y
            };
            *p = y - x;
        }
        if (x - before).amax() <= 1e-15 * scale {
            break;
        }
    }
    let m = eig.eigenvectors * Matrix3::from_diagonal(&x) * eig.eigenvectors.transpose();
    Some(entries(&m))
}

/// How far an inertia `[Ixx, Ixy, Ixz, Iyy, Iyz, Izz]` (kg m^2) lies outside the physical
/// set, kg m^2: the larger of minus its smallest principal moment and the largest excess
/// of one principal moment over the sum of the other two; zero or less inside. With the
/// principal moments. `None` for a non-finite tensor.
pub fn physical_margin(i: &[f64; 6]) -> Option<(f64, [f64; 3])> {
    if !i.iter().all(|x| x.is_finite()) {
        return None;
    }
    let (not_definite, triangle, e) = principal_margins(&tensor(i));
    Some((not_definite.max(triangle), [e[0], e[1], e[2]]))
}

/// Sets every row's [`Physical`] verdict from its lane's ten means and, where the lane
/// has them, the 95% intervals of the principal inertias.
pub fn assess_physical(rows: &mut [SummaryRow]) {
    for (m, e) in lanes(rows) {
        let lane = |r: &&mut SummaryRow| r.method == m && r.estimator == e;
        let value = |p: &str| {
            rows.iter()
                .find(|r| r.method == m && r.estimator == e && r.parameter == p)
        };
        let v: Vec<f64> = PARAMETER_NAMES
            .iter()
            .map(|p| value(p).map_or(f64::NAN, |r| r.mean))
            .collect();
        let ci: Vec<Option<f64>> = ["Ixx", "Iyy", "Izz"]
            .iter()
            .map(|p| value(p).and_then(|r| r.ci95))
            .collect();
        let inertia = [v[4], v[5], v[6], v[7], v[8], v[9]];
        let (verdict, reason) = match physical_margin(&inertia) {
            _ if v[0].is_nan() || v[0] <= 0.0 => (
                Physical::No,
                Some(format!("mass {:.6} kg is not positive", v[0])),
            ),
            None => (
                Physical::No,
                Some("inertia has a non-finite entry".to_string()),
            ),
            // Physical to rounding: within 1e-9 of the largest principal moment, as the
            // per-window strict check (`model::check_inertia`) allows. A lane of bodies on
            // the boundary (ls-physical on a biased fit) averages to margins of ~1e-13.
            Some((margin, e))
                if margin <= ROUNDING * e.iter().fold(0.0f64, |x, y| x.max(y.abs())) =>
            {
                (Physical::Yes, None)
            }
            Some((margin, e)) => {
                // the 95% interval of a sum or difference of the three principal moments
                let (tolerance, basis) = match ci[..] {
                    [Some(a), Some(b), Some(c)] => {
                        ((a * a + b * b + c * c).sqrt(), "its 95% interval")
                    }
                    _ => (
                        0.01 * e.iter().fold(0.0f64, |x, y| x.max(y.abs())),
                        "1% of the largest principal moment",
                    ),
                };
                let what = if e.iter().any(|x| *x <= 0.0) {
                    "not positive definite"
                } else {
                    "breaks the triangle inequality"
                };
                let text = format!(
                    "inertia {what} by {margin:.3e} kg m^2 (principal moments {:.6}, {:.6}, {:.6}; {basis}: {tolerance:.3e})",
                    e[0], e[1], e[2]
                );
                (
                    if margin <= tolerance {
                        Physical::Marginal
                    } else {
                        Physical::No
                    },
                    Some(text),
                )
            }
        };
        let nearest = (verdict == Physical::Marginal)
            .then(|| nearest_physical(&inertia))
            .flatten();
        for r in rows.iter_mut().filter(|r| lane(r)) {
            r.physical = verdict;
            r.physical_reason = reason.clone();
            r.nearest_physical =
                nearest.map(|n| match INERTIA.iter().position(|p| *p == r.parameter) {
                    Some(k) => n[k],
                    None => r.mean,
                });
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::identify::output::{Method, PARAMETER_UNITS};

    fn lane(values: [f64; 10], inertia_ci: Option<f64>) -> Vec<SummaryRow> {
        PARAMETER_NAMES
            .iter()
            .zip(PARAMETER_UNITS)
            .enumerate()
            .map(|(k, (p, unit))| SummaryRow {
                method: Method::Contact,
                estimator: EstimatorKind::Ls,
                parameter: p,
                unit,
                mean: values[k],
                truth: None,
                error_percent: None,
                error_abs: None,
                ci95: inertia_ci.filter(|_| matches!(*p, "Ixx" | "Iyy" | "Izz")),
                ci95_covers: None,
                physical: Physical::No,
                physical_reason: Some("stale".into()),
                nearest_physical: Some(0.0),
            })
            .collect()
    }

    fn verdict(values: [f64; 10], ci: Option<f64>) -> (Physical, Option<String>) {
        let mut rows = lane(values, ci);
        assess_physical(&mut rows);
        assert!(rows.iter().all(|r| r.physical == rows[0].physical));
        (rows[0].physical, rows[0].physical_reason.clone())
    }

    /// A box, a thin plate exactly on the triangle inequality, the plate estimated a
    /// little outside it (marginal against its interval, no against a tighter one, and
    /// against 1% of the largest moment without one), an indefinite tensor and a
    /// negative mass.
    #[test]
    fn verdict_is_yes_marginal_or_no_by_the_margin_against_the_uncertainty() {
        let body = |ixx, iyy, izz, ixy| [100.0, 0.5, 0.0, 0.0, ixx, ixy, 0.0, iyy, 0.0, izz];
        assert_eq!(
            verdict(body(10.0, 12.0, 14.0, 1.0), None),
            (Physical::Yes, None)
        );
        assert_eq!(verdict(body(10.0, 20.0, 10.0, 0.0), None).0, Physical::Yes);
        // outside by rounding only (a boundary body's mean): physical
        assert_eq!(
            verdict(body(10.0, 20.0 + 1e-12, 10.0, 0.0), Some(0.1)).0,
            Physical::Yes
        );
        // 0.05 kg m^2 outside: the 95% interval of Iyy - Ixx - Izz is sqrt(3) ci
        let outside = body(10.0, 20.05, 10.0, 0.0);
        let (v, why) = verdict(outside, Some(0.1));
        assert_eq!(v, Physical::Marginal);
        let why = why.unwrap();
        assert!(why.contains("triangle inequality by 5.000e-2"), "{why}");
        assert_eq!(verdict(outside, Some(0.02)).0, Physical::No);
        // without an interval: 1% of 20.05 is 0.2005
        assert_eq!(verdict(outside, None).0, Physical::Marginal);
        assert_eq!(verdict(body(10.0, 20.5, 10.0, 0.0), None).0, Physical::No);
        let (v, why) = verdict(body(0.7, -30.5, -28.6, 14.6), Some(0.5));
        assert_eq!(v, Physical::No);
        assert!(why.unwrap().contains("not positive definite"));
        let mut negative_mass = body(10.0, 12.0, 14.0, 0.0);
        negative_mass[0] = -3.0;
        let (v, why) = verdict(negative_mass, None);
        assert_eq!(v, Physical::No);
        assert!(why.unwrap().contains("mass"));
    }

    /// The margin is exact on diagonal tensors and rotation-invariant.
    #[test]
    fn margin_is_the_distance_outside_in_principal_moments() {
        let (m, _) = physical_margin(&[1.0, 0.0, 0.0, 2.0, 0.0, 3.5]).unwrap();
        assert!((m - 0.5).abs() < 1e-12, "{m}");
        let (m, _) = physical_margin(&[1.0, 0.0, 0.0, -0.25, 0.0, 1.0]).unwrap();
        assert!((m - 0.25).abs() < 1e-12, "{m}");
        // the same tensor rotated about z by 0.4 rad
        let r = nalgebra::Rotation3::from_axis_angle(&nalgebra::Vector3::z_axis(), 0.4);
        let i =
            r * nalgebra::Matrix3::new(1.0, 0.0, 0.0, 0.0, 2.0, 0.0, 0.0, 0.0, 3.5) * r.transpose();
        let v = entries(&i);
        let (m, _) = physical_margin(&v).unwrap();
        assert!((m - 0.5).abs() < 1e-12, "{m}");
        assert!(physical_margin(&[f64::NAN, 0.0, 0.0, 1.0, 0.0, 1.0]).is_none());
    }

    /// A thin plate estimated 0.06 kg m^2 outside the triangle inequality, in rotated axes:
    /// the nearest physical inertia takes 0.02 from the largest principal moment and gives
    /// 0.02 to each of the others (the projection onto that face), in the same axes; a
    /// physical tensor is its own nearest; a negative moment is clamped to zero.
    #[test]
    fn nearest_physical_projects_the_principal_moments_onto_the_cone() {
        let r = nalgebra::Rotation3::from_euler_angles(0.3, -0.2, 0.7);
        let rotate = |d: Vector3<f64>| entries(&(r * Matrix3::from_diagonal(&d) * r.transpose()));
        let got = nearest_physical(&rotate(Vector3::new(10.0, 20.06, 10.0))).unwrap();
        let want = rotate(Vector3::new(10.02, 20.04, 10.02));
        for k in 0..6 {
            assert!(
                (got[k] - want[k]).abs() < 1e-9,
                "{k}: {} vs {}",
                got[k],
                want[k]
            );
        }
        let (margin, _) = physical_margin(&got).unwrap();
        assert!(margin <= 1e-9, "{margin}");
        let body = rotate(Vector3::new(3.0, 4.0, 5.0));
        let same = nearest_physical(&body).unwrap();
        assert!((0..6).all(|k| (same[k] - body[k]).abs() < 1e-12));
        let clamped = nearest_physical(&[-0.01, 0.0, 0.0, 1.0, 0.0, 1.0]).unwrap();
        assert!(
            clamped[0].abs() < 1e-12 && (clamped[3] - 1.0).abs() < 1e-12,
            "{clamped:?}"
        );
    }

    /// Only a marginal lane carries the nearest physical body: its inertia rows the
    /// projected values, its mass and centroid rows their means.
    #[test]
    fn only_marginal_lanes_get_the_nearest_body() {
        let mut rows = lane(
            [100.0, 0.5, 0.0, 0.0, 10.0, 0.0, 0.0, 20.06, 0.0, 10.0],
            Some(0.1),
        );
        assess_physical(&mut rows);
        let get = |rows: &[SummaryRow], p: &str| {
            rows.iter()
                .find(|r| r.parameter == p)
                .unwrap()
                .nearest_physical
        };
        assert_eq!(rows[0].physical, Physical::Marginal);
        assert_eq!(get(&rows, "m"), Some(100.0));
        assert!((get(&rows, "Iyy").unwrap() - 20.04).abs() < 1e-9);
        assert!((get(&rows, "Ixx").unwrap() - 10.02).abs() < 1e-9);
        let mut rows = lane(
            [100.0, 0.5, 0.0, 0.0, 10.0, 0.0, 0.0, 12.0, 0.0, 14.0],
            None,
        );
        assess_physical(&mut rows);
        assert!(rows.iter().all(|r| r.nearest_physical.is_none()));
    }
}
