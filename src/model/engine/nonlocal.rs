//! The nonlocal damage driver (`model.damage_radius_mm`, docs/model.md §3.1).
//!
//! With a radius `R` (m) each link's coupled driver is not its own `λ = √(a_n² + a_s²)` but the
//! weighted mean over the links of its slice whose midpoints lay within `R` of its own where
//! the specimen started:
//!
//! `λ̄_i = Σ_j w_ij λ_j / Σ_j w_ij`, `w_ij = (1 − (r_ij / R)²)²`,
//!
//! `r_ij` the distance of the two midpoints (m), the link itself included with `w_ii = 1`. A
//! broken link counts with the driver of its opening alone. The damage follows
//! `κ = max(κ, λ̄)` through the link's own softening law, so the strain that softens the
//! mastic is shared over the same millimetres at every disc size. Each step reads the links
//! as the last step left them, and every mean is summed in one fixed order, so the result
//! depends on neither the thread count nor a checkpoint's restore.

use glam::DVec2;
use serde::{Deserialize, Serialize};

use super::laws::Laws;
use super::CHUNK;
use crate::model::links::{BondStatus, Link};
use crate::model::neighbours::pairs_within;
use crate::model::team::{Split, Team};

/// The driver's radius and the links' places it is measured between; nothing for a local
/// model (radius 0).
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct NonlocalDriver {
    /// `R` (m); 0 for the local driver.
    radius: f64,
    /// Each link's midpoint where the specimen started (m); empty for the local driver.
    rest_midpoints: Vec<DVec2>,
    /// Derived from the midpoints: each link's neighbours and normalised weights.
    #[serde(skip)]
    neighbourhoods: Neighbourhoods,
    #[serde(skip)]
    splits: [Split; 2],
    /// Each link's `λ̄` from the links as the last step left them, set by [`Self::update`];
    /// empty for the local driver and until the first update after a restore.
    #[serde(skip)]
    drivers: Vec<f64>,
}

/// Two drivers are the same if they measure the same radius between the same places; the
/// rest follows.
impl PartialEq for NonlocalDriver {
    fn eq(&self, other: &Self) -> bool {
        self.radius == other.radius && self.rest_midpoints == other.rest_midpoints
    }
}

/// Compressed lists: link `k`'s neighbours are `neighbour[start[k]..start[k + 1]]` in
/// ascending order, with their weights divided by the list's total.
#[derive(Debug, Clone, Default)]
struct Neighbourhoods {
    start: Vec<u32>,
    neighbour: Vec<u32>,
    weight: Vec<f64>,
}

impl NonlocalDriver {
    /// The driver of radius `radius` (m) over `links` between discs at `positions`, whose
    /// slices `slice_of` gives; the local driver for a radius of 0.
    pub fn new(radius: f64, links: &[Link], positions: &[DVec2], slice_of: &[u16]) -> Self {
        if radius <= 0.0 {
            return NonlocalDriver::default();
        }
        let rest_midpoints = links.iter().map(|l| l.midpoint(positions)).collect();
        let mut driver = NonlocalDriver {
            radius,
            rest_midpoints,
            ..Default::default()
        };
        driver.derive(links, slice_of);
        driver
    }

    fn is_local(&self) -> bool {
        self.radius <= 0.0
    }

    /// What a restored state must hold for the driver: one midpoint per link.
    pub fn check(&self, links: usize) -> Result<(), String> {
        if self.is_local() || self.rest_midpoints.len() == links {
            Ok(())
        } else {
            Err(format!(
                "{} nonlocal midpoints for {links} links",
                self.rest_midpoints.len()
            ))
        }
    }

    /// The neighbourhoods of the midpoints: links of one slice within the radius.
    fn derive(&mut self, links: &[Link], slice_of: &[u16]) {
        let radius = self.radius;
        let mid = &self.rest_midpoints;
        let slice = |k: u32| slice_of[links[k as usize].i as usize];
        let pairs = pairs_within(mid, radius, |a, b| slice(a) == slice(b));
        let mut lists: Vec<Vec<(u32, f64)>> =
            (0..mid.len()).map(|k| vec![(k as u32, 1.0)]).collect();
        for (a, b) in pairs {
            let r = mid[a as usize].distance(mid[b as usize]) / radius;
            let w = (1.0 - r * r).powi(2);
            lists[a as usize].push((b, w));
            lists[b as usize].push((a, w));
        }
        let mut n = Neighbourhoods {
            start: Vec::with_capacity(mid.len() + 1),
            ..Default::default()
        };
        n.start.push(0);
        for mut list in lists {
            list.sort_by_key(|&(j, _)| j);
            let total: f64 = list.iter().map(|&(_, w)| w).sum();
            for (j, w) in list {
                n.neighbour.push(j);
                n.weight.push(w / total);
            }
            n.start.push(n.neighbour.len() as u32);
        }
        self.neighbourhoods = n;
    }

    /// Each link's nonlocal driver `λ̄`, one per link, as the last [`Self::update`] left
    /// them; empty for the local driver, whose links drive their damage themselves.
    pub fn drivers(&self) -> &[f64] {
        &self.drivers
    }

    /// Sets every link's driver to the weighted mean of the drivers the links hold now;
    /// nothing for the local driver. Derives the neighbourhoods first after a restore.
    pub fn update(&mut self, team: &Team, links: &[Link], slice_of: &[u16], laws: &Laws) {
        if self.is_local() {
            return;
        }
        if self.neighbourhoods.start.len() != links.len() + 1 {
            self.derive(links, slice_of);
        }
        let local: Vec<f64> = team
            .map(
                &mut self.splits[0],
                links.chunks(CHUNK).collect(),
                |chunk| {
                    chunk
                        .iter()
                        .map(|link| local_driver(link, laws))
                        .collect::<Vec<_>>()
                },
            )
            .concat();
        self.drivers = self.means(team, &local);
    }

    /// The weighted mean of `values`, one per link, over each link's neighbourhood, each
    /// summed over the neighbours in ascending order.
    fn means(&mut self, team: &Team, values: &[f64]) -> Vec<f64> {
        let n = &self.neighbourhoods;
        let chunks = (0..values.len().div_ceil(CHUNK)).collect();
        team.map(&mut self.splits[1], chunks, |c| {
            (c * CHUNK..values.len().min((c + 1) * CHUNK))
                .map(|k| {
                    let range = n.start[k] as usize..n.start[k + 1] as usize;
                    n.neighbour[range.clone()]
                        .iter()
                        .zip(&n.weight[range])
                        .map(|(&j, &w)| w * values[j as usize])
                        .sum::<f64>()
                })
                .collect::<Vec<_>>()
        })
        .concat()
    }
}

/// A link's own driver as the last step left it: the coupled `λ` of its opening and slip for
/// an intact link, of its opening alone for a broken one.
fn local_driver(link: &Link, laws: &Laws) -> f64 {
    let law = &laws.link[link.kind as usize];
    match link.status {
        BondStatus::Intact => law.bond.coupled_driver(
            link.opening,
            link.slip,
            law.pressed(&link.damage, link.opening, link.burgers_normal.force),
        ),
        BondStatus::BrokenTension | BondStatus::BrokenShear => {
            law.bond.coupled_driver(link.opening, 0.0, 0.0)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::links::{link_pairs, LinkKind};
    use crate::model::material::Material;
    use crate::model::specimen::hex_lattice;

    /// The specimen's triangular lattice of mastic discs `spacing` (m) apart within `radius`
    /// (m), its neighbours linked: the links' midpoints form a kagome lattice, each site of
    /// which is a centre of inversion of the whole lattice.
    fn lattice(radius: f64, spacing: f64) -> (Vec<DVec2>, Vec<Link>) {
        let positions = hex_lattice(radius, spacing, 0.0);
        let mastic = vec![Material::Mastic; positions.len()];
        let links = link_pairs(&positions, &mastic, &vec![0; positions.len()], spacing)
            .into_iter()
            .map(|(i, j)| Link::new(i, j, LinkKind::MasticMastic, 0.0))
            .collect();
        (positions, links)
    }

    #[test]
    fn weights_sum_to_one_and_a_constant_field_stays_constant() {
        let (positions, links) = lattice(10e-3, 1e-3);
        let slice_of = vec![0; positions.len()];
        let mut driver = NonlocalDriver::new(2.5e-3, &links, &positions, &slice_of);
        let n = &driver.neighbourhoods;
        for k in 0..links.len() {
            let range = n.start[k] as usize..n.start[k + 1] as usize;
            let total: f64 = n.weight[range.clone()].iter().sum();
            assert!((total - 1.0).abs() < 1e-12);
            assert!(n.neighbour[range].contains(&(k as u32)));
        }
        let means = driver.means(&Team::solo(), &vec![1.75; links.len()]);
        assert!(means.iter().all(|m| (m - 1.75).abs() < 1e-12));
    }

    #[test]
    fn a_linear_field_keeps_its_value_where_the_neighbourhood_is_whole() {
        let (spacing, radius) = (1e-3, 2.3e-3);
        let (positions, links) = lattice(12e-3, spacing);
        let field = |p: DVec2| 0.3 + 400.0 * p.x - 250.0 * p.y;
        let values: Vec<f64> = links
            .iter()
            .map(|l| field(l.midpoint(&positions)))
            .collect();
        let slice_of = vec![0; positions.len()];
        let mut driver = NonlocalDriver::new(radius, &links, &positions, &slice_of);
        let means = driver.means(&Team::solo(), &values);
        // The three sublattices of the kagome lattice are alike, so a neighbourhood missing
        // no site holds as many links as the largest.
        let n = &driver.neighbourhoods;
        let size = |k: usize| n.start[k + 1] - n.start[k];
        let whole = (0..links.len()).map(size).max().unwrap();
        let mut interior = 0;
        let mut edge_error: f64 = 0.0;
        for k in 0..links.len() {
            let error = (means[k] - values[k]).abs();
            if size(k) == whole {
                interior += 1;
                assert!(error < 1e-12, "link {k}: {error}");
            } else {
                edge_error = edge_error.max(error);
            }
        }
        assert!(interior > 200, "{interior}");
        // At the edges the neighbourhood is one-sided and the mean is pulled inward: the
        // check above is not one that any mean would pass.
        assert!(edge_error > 1e-3, "{edge_error}");
    }

    #[test]
    fn the_slices_do_not_share_their_drivers() {
        let (mut positions, mut links) = lattice(5e-3, 1e-3);
        let (copy, copy_links) = (positions.clone(), links.clone());
        let offset = positions.len() as u32;
        positions.extend(copy);
        links.extend(
            copy_links
                .into_iter()
                .map(|l| Link::new(l.i + offset, l.j + offset, l.kind, 0.0)),
        );
        let slice_of: Vec<u16> = (0..positions.len())
            .map(|k| (k >= offset as usize) as u16)
            .collect();
        let mut driver = NonlocalDriver::new(3e-3, &links, &positions, &slice_of);
        let half = links.len() / 2;
        let values: Vec<f64> = (0..links.len())
            .map(|k| if k < half { 1.0 } else { 5.0 })
            .collect();
        let means = driver.means(&Team::solo(), &values);
        assert!(means[..half].iter().all(|m| (m - 1.0).abs() < 1e-12));
        assert!(means[half..].iter().all(|m| (m - 5.0).abs() < 1e-12));
    }

    #[test]
    fn a_restored_driver_derives_the_same_neighbourhoods() {
        let (positions, links) = lattice(6e-3, 1e-3);
        let slice_of = vec![0; positions.len()];
        let mut built = NonlocalDriver::new(2e-3, &links, &positions, &slice_of);
        let bytes = bincode::serde::encode_to_vec(&built, bincode::config::standard()).unwrap();
        let (mut restored, _): (NonlocalDriver, usize) =
            bincode::serde::decode_from_slice(&bytes, bincode::config::standard()).unwrap();
        assert_eq!(restored, built);
        assert!(restored.neighbourhoods.start.is_empty());
        let values: Vec<f64> = (0..links.len()).map(|k| (k as f64 * 0.37).sin()).collect();
        restored.derive(&links, &slice_of);
        let team = Team::solo();
        assert_eq!(restored.means(&team, &values), built.means(&team, &values));
    }
}
