//! The steel fixtures a test puts against the specimen, each a rigid row of steel discs
//! seated so that it just touches the specimen: the curved loading strips of the indirect
//! tension rig, and the rollers of semi-circular bending. A fixture's discs overlap their
//! neighbours (spacing half a disc), so the specimen meets a smooth steel face.

use glam::DVec2;

/// Steel discs per disc diameter along a fixture's face.
const DISCS_PER_DIAMETER: f64 = 2.0;
/// Half the angle of a roller's arc of discs (rad): the part of the roller that can touch
/// the specimen while it bends.
const ROLLER_HALF_ARC: f64 = 40.0 * std::f64::consts::PI / 180.0;

/// The top and bottom loading strips for a disc specimen of radius `radius` (m): steel discs
/// spanning `width` (m) of arc on the vertical diameter. The discrete specimen's edge is
/// jagged on the scale of a disc, so each steel disc sits on its own radius, just touching the
/// specimen disc under it: the strip is seated from the start. `None` if a strip would touch
/// no specimen disc.
pub fn strips(specimen: &[DVec2], radius: f64, width: f64, d: f64) -> Option<[Vec<DVec2>; 2]> {
    let half_angle = (width / (2.0 * radius)).asin();
    let spacing = d / DISCS_PER_DIAMETER;
    let count = ((2.0 * half_angle * radius / spacing).ceil() as usize).max(1) + 1;
    let strip = |sign: f64| -> Option<Vec<DVec2>> {
        let axis = std::f64::consts::FRAC_PI_2 * sign;
        (0..count)
            .map(|k| {
                let a = axis - half_angle + 2.0 * half_angle * k as f64 / (count - 1) as f64;
                let u = DVec2::new(a.cos(), a.sin());
                // Smallest radius along u at which a disc touches no specimen disc.
                let seat = specimen
                    .iter()
                    .filter_map(|p| {
                        let along = p.dot(u);
                        let across = p.perp_dot(u);
                        (along > 0.0 && across.abs() < d)
                            .then(|| along + (d * d - across * across).sqrt())
                    })
                    .fold(f64::NAN, f64::max);
                (!seat.is_nan()).then(|| u * seat)
            })
            .collect()
    };
    Some([strip(1.0)?, strip(-1.0)?])
}

/// Which way a roller faces the specimen.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Facing {
    /// Under the specimen, pushing up (a support).
    Up,
    /// Over the specimen, pushing down (a loading head).
    Down,
}

/// A roller seated against the specimen: its axle (the centre of its circle) and the centres
/// of its arc of steel discs (m).
#[derive(Debug, Clone, PartialEq)]
pub struct Roller {
    pub axle: DVec2,
    pub discs: Vec<DVec2>,
}

/// A roller of diameter `diameter` (m) at `x` (m), facing the specimen: the arc of steel discs
/// whose outer edge is the roller's face, moved vertically until it just touches the nearest
/// specimen disc. `None` if no specimen disc lies across its path.
pub fn roller(specimen: &[DVec2], x: f64, diameter: f64, facing: Facing, d: f64) -> Option<Roller> {
    let r = 0.5 * d;
    // Disc centres lie on a circle one disc radius inside the roller's face.
    let arc_radius = (0.5 * diameter - r).max(0.0);
    let axis = match facing {
        Facing::Up => std::f64::consts::FRAC_PI_2,
        Facing::Down => -std::f64::consts::FRAC_PI_2,
    };
    let count =
        ((2.0 * ROLLER_HALF_ARC * arc_radius * DISCS_PER_DIAMETER / d).ceil() as usize).max(1) + 1;
    let offsets: Vec<DVec2> = (0..count)
        .map(|k| {
            let a = if count == 1 {
                axis
            } else {
                axis - ROLLER_HALF_ARC + 2.0 * ROLLER_HALF_ARC * k as f64 / (count - 1) as f64
            };
            arc_radius * DVec2::new(a.cos(), a.sin())
        })
        .collect();
    // The roller's centre height at which each of its discs just touches each specimen disc
    // in its column; the nearest of them seats the roller.
    let contact_heights = offsets.iter().flat_map(|offset| {
        specimen.iter().filter_map(move |p| {
            let across = p.x - (x + offset.x);
            (across.abs() < d).then(|| {
                let rise = (d * d - across * across).sqrt();
                match facing {
                    Facing::Up => p.y - rise - offset.y,
                    Facing::Down => p.y + rise - offset.y,
                }
            })
        })
    });
    let centre_y = match facing {
        Facing::Up => contact_heights.fold(f64::NAN, f64::min),
        Facing::Down => contact_heights.fold(f64::NAN, f64::max),
    };
    if centre_y.is_nan() {
        return None;
    }
    let axle = DVec2::new(x, centre_y);
    Some(Roller {
        axle,
        discs: offsets.into_iter().map(|o| axle + o).collect(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A flat row of discs on y = 0 and a disc above it at x = 0.
    fn row(d: f64) -> Vec<DVec2> {
        (-10..=10).map(|k| DVec2::new(k as f64 * d, 0.0)).collect()
    }

    fn nearest(a: &[DVec2], b: &[DVec2]) -> f64 {
        a.iter()
            .flat_map(|p| b.iter().map(move |q| p.distance(*q)))
            .fold(f64::INFINITY, f64::min)
    }

    #[test]
    fn a_roller_under_a_flat_row_touches_it_without_overlap() {
        let d = 1e-3;
        let specimen = row(d);
        let Roller {
            axle,
            discs: support,
        } = roller(&specimen, 0.3e-3, 6e-3, Facing::Up, d).unwrap();
        assert!((nearest(&support, &specimen) - d).abs() < 1e-12);
        assert!(support.iter().all(|p| p.y < 0.0));
        // The discs lie on one circle about a centre under x = 0.3 mm, one disc radius inside
        // the roller's face, symmetric about it.
        let arc = 3e-3 - 0.5 * d;
        let first = support[0];
        let centre = DVec2::new(
            0.3e-3,
            first.y - (arc * arc - (first.x - 0.3e-3).powi(2)).sqrt(),
        );
        for p in &support {
            assert!((p.distance(centre) - arc).abs() < 1e-12);
        }
        assert!(
            axle.distance(centre) < 1e-12,
            "axle {axle}, centre {centre}"
        );
        let mean_x = support.iter().map(|p| p.x).sum::<f64>() / support.len() as f64;
        assert!((mean_x - 0.3e-3).abs() < 1e-12);
    }

    #[test]
    fn a_head_over_a_row_touches_it_from_above() {
        let d = 1e-3;
        let specimen = row(d);
        let head = roller(&specimen, 0.0, 6e-3, Facing::Down, d).unwrap().discs;
        assert!((nearest(&head, &specimen) - d).abs() < 1e-12);
        assert!(head.iter().all(|p| p.y > 0.0));
    }

    #[test]
    fn a_roller_beside_the_specimen_is_refused() {
        let d = 1e-3;
        assert!(roller(&row(d), 1.0, 6e-3, Facing::Up, d).is_none());
    }
}
