//! Reading a category's `params` table: every value is a number or a `[min, max]` range that
//! instances draw from; unknown keys are errors that name the key.

use std::collections::BTreeSet;

use rand::Rng;
use toml::{Table, Value};

use crate::error::{SimError, SimResult};

/// A `[min, max]` range of a parameter (a fixed value has `min == max`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Range(pub f64, pub f64);

impl Range {
    /// A draw from the range (the value itself when it is fixed).
    pub fn draw(&self, rng: &mut impl Rng) -> f64 {
        if self.1 > self.0 {
            rng.random_range(self.0..=self.1)
        } else {
            self.0
        }
    }
}

/// Typed access to one object's `params`, with its key path for messages.
pub struct ParamReader<'a> {
    table: &'a Table,
    key: String,
    used: BTreeSet<String>,
}

impl<'a> ParamReader<'a> {
    /// A reader of `table`, which sits at `key` in the spec (e.g. `scene.objects[0].params`).
    pub fn new(table: &'a Table, key: &str) -> Self {
        Self {
            table,
            key: key.to_string(),
            used: BTreeSet::new(),
        }
    }

    /// The spec key of parameter `name`, for messages about how parameters combine.
    pub fn key_of(&self, name: &str) -> String {
        format!("{}.{name}", self.key)
    }

    fn number(&self, name: &str, v: &Value) -> SimResult<f64> {
        match v {
            Value::Float(x) if x.is_finite() => Ok(*x),
            Value::Integer(i) => Ok(*i as f64),
            _ => Err(SimError::spec(
                self.key_of(name),
                format!("expected a finite number, found {v}"),
            )),
        }
    }

    /// A range parameter with `default` (bounds inclusive), which must lie in `[lo, hi]`.
    pub fn range(&mut self, name: &str, default: [f64; 2], lo: f64, hi: f64) -> SimResult<Range> {
        self.used.insert(name.to_string());
        let r = match self.table.get(name) {
            None => Range(default[0], default[1]),
            Some(Value::Array(a)) if a.len() == 2 => {
                Range(self.number(name, &a[0])?, self.number(name, &a[1])?)
            }
            Some(Value::Array(a)) => {
                return Err(SimError::spec(
                    self.key_of(name),
                    format!("expected a number or [min, max], found {} values", a.len()),
                ));
            }
            Some(v) => {
                let x = self.number(name, v)?;
                Range(x, x)
            }
        };
        if r.0 > r.1 || r.0 < lo || r.1 > hi {
            return Err(SimError::spec(
                self.key_of(name),
                format!(
                    "expected min ≤ max within [{lo}, {hi}], found [{}, {}]",
                    r.0, r.1
                ),
            ));
        }
        Ok(r)
    }

    /// A fixed 2-vector parameter such as a zone's `size = [x, y]`, each component in `[lo, hi]`.
    pub fn vec2(&mut self, name: &str, default: [f64; 2], lo: f64, hi: f64) -> SimResult<[f64; 2]> {
        self.used.insert(name.to_string());
        let v = match self.table.get(name) {
            None => default,
            Some(Value::Array(a)) if a.len() == 2 => {
                [self.number(name, &a[0])?, self.number(name, &a[1])?]
            }
            Some(v) => {
                return Err(SimError::spec(
                    self.key_of(name),
                    format!("expected [x, y], found {v}"),
                ));
            }
        };
        if v.iter().any(|x| *x < lo || *x > hi) {
            return Err(SimError::spec(
                self.key_of(name),
                format!("components must lie in [{lo}, {hi}], found {v:?}"),
            ));
        }
        Ok(v)
    }

    /// An optional fixed colour `[r, g, b]` in [0, 1].
    pub fn colour(&mut self, name: &str) -> SimResult<Option<[f64; 3]>> {
        self.used.insert(name.to_string());
        match self.table.get(name) {
            None => Ok(None),
            Some(Value::Array(a)) if a.len() == 3 => {
                let mut c = [0.0; 3];
                for (k, v) in a.iter().enumerate() {
                    c[k] = self.number(name, v)?;
                }
                if c.iter().all(|x| (0.0..=1.0).contains(x)) {
                    Ok(Some(c))
                } else {
                    Err(SimError::spec(
                        self.key_of(name),
                        format!("colour components must lie in [0, 1], found {c:?}"),
                    ))
                }
            }
            Some(v) => Err(SimError::spec(
                self.key_of(name),
                format!("expected [r, g, b], found {v}"),
            )),
        }
    }

    /// Fails on keys that no accessor asked for, listing the known ones.
    pub fn finish(self, category: &str) -> SimResult<()> {
        for k in self.table.keys() {
            if !self.used.contains(k) {
                let known: Vec<&str> = self.used.iter().map(String::as_str).collect();
                return Err(SimError::spec(
                    self.key_of(k),
                    format!(
                        "unknown parameter of category `{category}` (known: {})",
                        known.join(", ")
                    ),
                ));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_ranges_and_unknown_keys() {
        let t: Table = "radius = [0.03, 0.05]\nheight = 0.1\nwobble = 2"
            .parse()
            .unwrap();
        let mut p = ParamReader::new(&t, "scene.objects[0].params");
        assert_eq!(
            p.range("radius", [0.0, 1.0], 0.0, 1.0).unwrap(),
            Range(0.03, 0.05)
        );
        assert_eq!(
            p.range("height", [0.0, 1.0], 0.0, 1.0).unwrap(),
            Range(0.1, 0.1)
        );
        assert_eq!(
            p.range("wall", [0.004, 0.006], 0.0, 1.0).unwrap(),
            Range(0.004, 0.006)
        );
        let err = p.finish("cup").unwrap_err().to_string();
        assert_eq!(
            err,
            "`scene.objects[0].params.wobble`: unknown parameter of category `cup` (known: height, radius, wall)"
        );
        let t: Table = "radius = [0.05, 0.03]".parse().unwrap();
        let err = ParamReader::new(&t, "p")
            .range("radius", [0.0, 1.0], 0.0, 1.0)
            .unwrap_err();
        assert!(err.to_string().contains("min ≤ max"), "{err}");
    }
}
