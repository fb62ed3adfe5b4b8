//! The three materials and the mixture's volumetrics.

use serde::{Deserialize, Serialize};

use crate::model::params::SpecimenParams;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[repr(u8)]
pub enum Material {
    Aggregate = 0,
    Mastic = 1,
    Steel = 2,
}

/// Volume split of the mixture between coarse aggregate, mastic and air.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Volumetrics {
    /// Area (volume) fraction of the specimen occupied by coarse aggregate.
    pub aggregate_fraction: f64,
    /// Area fraction occupied by mastic.
    pub mastic_fraction: f64,
    /// Density of the mastic: binder plus the aggregate finer than the cut size (kg/m³).
    pub mastic_density_kg_m3: f64,
}

/// Fraction of aggregate mass passing `size` (linear interpolation on log size).
pub fn passing_at(spec: &SpecimenParams, size: f64) -> f64 {
    let sieves = &spec.sieves_m;
    let passing = &spec.passing;
    if size >= sieves[0] {
        return 1.0;
    }
    for k in 1..sieves.len() {
        if size >= sieves[k] {
            let t = (size.ln() - sieves[k].ln()) / (sieves[k - 1].ln() - sieves[k].ln());
            return passing[k] + t * (passing[k - 1] - passing[k]);
        }
    }
    let last = sieves.len() - 1;
    passing[last] * size / sieves[last]
}

/// Splits the mixture by volume. Per unit mass of mixture, the binder is `P_b`, the coarse
/// aggregate `(1 − P_b)(1 − p_cut)` and the fines `(1 − P_b) p_cut`, where `p_cut` passes the
/// smallest size modelled as aggregate; the mastic is binder plus fines; the air voids take
/// their configured share of the whole.
pub fn volumetrics(spec: &SpecimenParams, aggregate_density: f64) -> Volumetrics {
    let p_b = spec.binder_content;
    let p_cut = passing_at(spec, spec.aggregate_min_size_m);
    let coarse_mass = (1.0 - p_b) * (1.0 - p_cut);
    let fines_mass = (1.0 - p_b) * p_cut;
    let coarse_volume = coarse_mass / aggregate_density;
    let binder_volume = p_b / spec.binder_density_kg_m3;
    let fines_volume = fines_mass / aggregate_density;
    let mastic_volume = binder_volume + fines_volume;
    let solid = 1.0 - spec.air_voids;
    let aggregate_fraction = solid * coarse_volume / (coarse_volume + mastic_volume);
    Volumetrics {
        aggregate_fraction,
        mastic_fraction: solid - aggregate_fraction,
        mastic_density_kg_m3: (p_b + fines_mass) / mastic_volume,
    }
}
