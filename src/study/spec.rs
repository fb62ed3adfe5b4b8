//! The study file: a config, its seeds, the design and the inputs to vary, each a numeric
//! config field named by its dotted path with a range. A scalar field takes values from `low`
//! to `high`; a vector field (such as `gradation.passing_pct`) moves by one sample variable
//! t ∈ [0, 1] from the `low` vector to the `high` one, `low + t (high − low)`.
//!
//! A field is set in the config's canonical TOML (every field present, defaults included),
//! which is then parsed and validated as any config is: every numeric field can be varied and
//! a value the config refuses is refused with the config's own message. Every entry is checked
//! (the path exists and is numeric, low ≤ high, each end of its range alone passes the
//! config's validation) before anything runs, and errors name the study file and the entry.

use std::path::{Path, PathBuf};

use anyhow::{anyhow, bail, Context, Result};
use serde::{Deserialize, Serialize};
use toml::Value;

use crate::config::{Config, ConfigError};

/// The sampling method of a study.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Method {
    /// Latin hypercube: `samples` points.
    Lhs,
    /// Morris elementary effects: `samples` trajectories of k + 1 points each.
    Morris,
}

impl Method {
    pub fn as_str(self) -> &'static str {
        match self {
            Method::Lhs => "lhs",
            Method::Morris => "morris",
        }
    }
}

/// A study file as written.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct StudyFile {
    config: PathBuf,
    seeds: Vec<u64>,
    samples: usize,
    method: Method,
    /// Grid levels of the Morris design.
    #[serde(default = "default_levels")]
    levels: u32,
    /// Seed of the design's random generator.
    #[serde(default = "default_design_seed")]
    design_seed: u64,
    #[serde(default)]
    vary: Vec<VaryEntry>,
}

fn default_levels() -> u32 {
    4
}

fn default_design_seed() -> u64 {
    1
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct VaryEntry {
    field: String,
    low: Value,
    high: Value,
}

/// The range of one varied field.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Range {
    /// A number; `integer` fields take the nearest whole value.
    Scalar { low: f64, high: f64, integer: bool },
    /// A vector of numbers, moved as one between two vectors of its length.
    Vector { low: Vec<f64>, high: Vec<f64> },
}

/// One varied field.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Vary {
    /// Dotted path of the config field, e.g. `specimen.air_voids_pct`.
    pub field: String,
    pub range: Range,
}

impl Vary {
    /// The field's TOML value at `u` ∈ [0, 1] of its range.
    pub fn value_at(&self, u: f64) -> Value {
        match &self.range {
            Range::Scalar {
                low,
                high,
                integer: false,
            } => Value::Float(low + u * (high - low)),
            Range::Scalar {
                low,
                high,
                integer: true,
            } => Value::Integer((low + u * (high - low)).round() as i64),
            Range::Vector { low, high } => Value::Array(
                low.iter()
                    .zip(high)
                    .map(|(l, h)| Value::Float(l + u * (h - l)))
                    .collect(),
            ),
        }
    }

    /// What study.csv shows for `u`: the value of a scalar field, the sample variable t = u of
    /// a vector field.
    pub fn column_at(&self, u: f64) -> f64 {
        match self.value_at(u) {
            Value::Float(v) => v,
            Value::Integer(v) => v as f64,
            _ => u,
        }
    }
}

/// A study, checked.
#[derive(Debug, Clone)]
pub struct Study {
    /// The study file.
    pub path: PathBuf,
    /// The config file, as resolved from the study file's folder.
    pub config_path: PathBuf,
    /// The config's canonical TOML, every field present.
    base: toml::Table,
    pub seeds: Vec<u64>,
    pub samples: usize,
    pub method: Method,
    pub levels: u32,
    pub design_seed: u64,
    pub vary: Vec<Vary>,
}

impl Study {
    /// Reads and checks a study file: the config it names loads, and every `[[vary]]` entry is a
    /// numeric field with a range whose ends pass the config's validation.
    pub fn load(path: &Path) -> Result<Study> {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("cannot read study {}", path.display()))?;
        let file: StudyFile = toml::from_str(&text)
            .map_err(|e| anyhow!("study {}: {}", path.display(), e.to_string().trim_end()))?;
        let fail = |problem: String| anyhow!("study {}: {problem}", path.display());
        if file.seeds.is_empty() {
            return Err(fail("`seeds` is empty: give at least one seed".into()));
        }
        for (k, seed) in file.seeds.iter().enumerate() {
            if file.seeds[..k].contains(seed) {
                return Err(fail(format!("seed {seed} is listed twice in `seeds`")));
            }
        }
        if file.samples == 0 {
            return Err(fail("`samples` must be at least 1".into()));
        }
        if file.method == Method::Morris && (file.levels < 2 || !file.levels.is_multiple_of(2)) {
            return Err(fail(format!(
                "`levels` must be even and at least 2 (Morris grid), got {}",
                file.levels
            )));
        }
        if file.vary.is_empty() {
            return Err(fail(
                "no [[vary]] entry: name at least one field to vary".into(),
            ));
        }
        let folder = path.parent().unwrap_or(Path::new("."));
        let config_path = folder.join(&file.config);
        let config = Config::load(&config_path).map_err(|e| fail(format!("{e}")))?;
        let base: toml::Table =
            toml::from_str(&config.to_toml()).expect("a config's canonical TOML parses as a table");
        let mut study = Study {
            path: path.to_path_buf(),
            config_path,
            base,
            seeds: file.seeds,
            samples: file.samples,
            method: file.method,
            levels: file.levels,
            design_seed: file.design_seed,
            vary: Vec::new(),
        };
        for (k, entry) in file.vary.iter().enumerate() {
            let at = |problem: String| {
                anyhow!(
                    "study {}: [[vary]] entry {} (field `{}`): {problem}",
                    path.display(),
                    k + 1,
                    entry.field
                )
            };
            if study.vary.iter().any(|v| v.field == entry.field) {
                return Err(at("the field is varied twice".into()));
            }
            let vary = Vary {
                field: entry.field.clone(),
                range: study.range(entry).map_err(at)?,
            };
            for (end, u) in [("low", 0.0), ("high", 1.0)] {
                study
                    .config_with(&[(&vary, u)])
                    .map_err(|e| at(format!("the {end} end does not make a valid config: {e}")))?;
            }
            study.vary.push(vary);
        }
        Ok(study)
    }

    /// The range of an entry, from the kind of value its field holds in the config.
    fn range(&self, entry: &VaryEntry) -> Result<Range, String> {
        if entry.field == "seed" {
            return Err("the specimen's seed is varied by `seeds`, not [[vary]]".into());
        }
        let current = match lookup(&self.base, &entry.field) {
            Ok(value) => value.clone(),
            Err(missing) => self
                .optional_number(&entry.field, &entry.low)?
                .ok_or(missing)?,
        };
        let number = |v: &Value, end: &str| match v {
            Value::Float(x) => Ok(*x),
            Value::Integer(x) => Ok(*x as f64),
            other => Err(format!(
                "`{end}` must be a number, got {}",
                other.type_str()
            )),
        };
        let numbers = |v: &Value, end: &str, len: usize| -> Result<Vec<f64>, String> {
            let Value::Array(items) = v else {
                return Err(format!(
                    "`{end}` must be an array of {len} numbers (the field is a vector), got {}",
                    v.type_str()
                ));
            };
            if items.len() != len {
                return Err(format!(
                    "`{end}` has {} numbers, the field has {len}",
                    items.len()
                ));
            }
            items.iter().map(|x| number(x, end)).collect()
        };
        let range = match &current {
            Value::Float(_) | Value::Integer(_) => Range::Scalar {
                low: number(&entry.low, "low")?,
                high: number(&entry.high, "high")?,
                integer: matches!(current, Value::Integer(_)),
            },
            Value::Array(items)
                if items
                    .iter()
                    .all(|x| matches!(x, Value::Float(_) | Value::Integer(_))) =>
            {
                Range::Vector {
                    low: numbers(&entry.low, "low", items.len())?,
                    high: numbers(&entry.high, "high", items.len())?,
                }
            }
            other => {
                return Err(format!(
                    "not a numeric field (it holds a {})",
                    other.type_str()
                ))
            }
        };
        match &range {
            Range::Scalar { low, high, .. } => {
                if !(low.is_finite() && high.is_finite()) {
                    return Err(format!("low {low} and high {high} must be finite"));
                }
                if low > high {
                    return Err(format!("low {low} is above high {high}"));
                }
            }
            Range::Vector { low, high } => {
                for (i, (l, h)) in low.iter().zip(high).enumerate() {
                    if !(l.is_finite() && h.is_finite()) {
                        return Err(format!("low and high must be finite (element {i})"));
                    }
                    if l > h {
                        return Err(format!("element {i}: low {l} is above high {h}"));
                    }
                }
            }
        }
        Ok(range)
    }

    /// A number for an optional field that the config leaves out (its canonical text has no
    /// line for it, e.g. `specimen.lattice_angle_deg`): `Some` when the config accepts the
    /// field set to 0 or to the entry's `low`, as a float or a whole number, `None` when it
    /// knows no such numeric field, and the config's own refusal when it knows the field but
    /// not in this config (e.g. `model.softening_drop_um` without two-branch softening).
    fn optional_number(&self, path: &str, low: &Value) -> Result<Option<Value>, String> {
        let mut refusal = None;
        // A whole-number field (e.g. `specimen.slices`) takes neither 0.0 nor `low = 1.0`,
        // so each probe is also tried as an integer.
        let whole = match low {
            Value::Float(x) if x.fract() == 0.0 && x.abs() < 1e15 => {
                Some(Value::Integer(*x as i64))
            }
            _ => None,
        };
        for probe in [Value::Float(0.0), Value::Integer(0), low.clone()]
            .into_iter()
            .chain(whole)
        {
            let mut table = self.base.clone();
            if set(&mut table, path, probe.clone()).is_err() {
                continue;
            }
            match self.read(&table) {
                Ok(_) => return Ok(Some(probe)),
                Err(e) => {
                    if let Some(ConfigError::Invalid { field, problem, .. }) = e.downcast_ref() {
                        if field == path {
                            refusal = Some(problem.clone());
                        }
                    }
                }
            }
        }
        match refusal {
            Some(problem) => Err(format!("the config refuses it: {problem}")),
            None => Ok(None),
        }
    }

    /// The config of `table`, read and validated as `itsdem simulate` reads a file.
    fn read(&self, table: &toml::Table) -> Result<Config> {
        let text = toml::to_string(table)?;
        Config::from_toml(&text, &self.config_path).map_err(Into::into)
    }

    /// The config with each of the given fields at its place `u` in its range.
    pub fn config_with(&self, values: &[(&Vary, f64)]) -> Result<Config> {
        let mut table = self.base.clone();
        for (vary, u) in values {
            set(&mut table, &vary.field, vary.value_at(*u)).map_err(|e| anyhow!(e))?;
        }
        self.read(&table)
    }

    /// The config of a design point: field j at `point[j]` of its range.
    pub fn config_at(&self, point: &[f64]) -> Result<Config> {
        if point.len() != self.vary.len() {
            bail!(
                "a design point of {} coordinates for {} fields",
                point.len(),
                self.vary.len()
            );
        }
        let values: Vec<(&Vary, f64)> = self.vary.iter().zip(point.iter().copied()).collect();
        self.config_with(&values)
    }

    /// The number of design points: `samples` for LHS, `samples` × (k + 1) for Morris.
    pub fn points(&self) -> usize {
        match self.method {
            Method::Lhs => self.samples,
            Method::Morris => self.samples * (self.vary.len() + 1),
        }
    }
}

/// The value at a dotted path of a table, or which part of the path is not there.
fn lookup<'a>(table: &'a toml::Table, path: &str) -> Result<&'a Value, String> {
    let mut keys = path.split('.');
    let first = keys.next().unwrap_or("");
    let mut value = table
        .get(first)
        .ok_or_else(|| no_such_field(path, first, table))?;
    for key in keys {
        let Value::Table(inner) = value else {
            return Err(format!("no such config field (`{first}` has no fields)"));
        };
        value = inner
            .get(key)
            .ok_or_else(|| no_such_field(path, key, inner))?;
    }
    Ok(value)
}

fn no_such_field(path: &str, key: &str, table: &toml::Table) -> String {
    let known: Vec<&str> = table.keys().map(String::as_str).collect();
    format!(
        "no such config field: `{key}` of `{path}` is not one of {}",
        known.join(", ")
    )
}

/// Sets the value at a dotted path whose parent tables exist, adding the last key if the table
/// leaves it out (an optional field; the config's parser then judges it).
fn set(table: &mut toml::Table, path: &str, new: Value) -> Result<(), String> {
    let (parents, last) = match path.rsplit_once('.') {
        Some((parents, last)) => (Some(parents), last),
        None => (None, path),
    };
    let mut current = table;
    for key in parents.into_iter().flat_map(|p| p.split('.')) {
        current = match current.get_mut(key) {
            Some(Value::Table(inner)) => inner,
            _ => return Err(format!("no such config field `{path}`")),
        };
    }
    current.insert(last.to_string(), new);
    Ok(())
}
