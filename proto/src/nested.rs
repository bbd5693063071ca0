//! Q-maps as nested JSON arrays.
//!
//! The learner stores a neuron's Q-map flat, row-major over the action axes
//! (first axis slowest), which is what its inner loops want; people and
//! plotting tools want `q[i][j]` with the first axis outermost (SPEC.md
//! section 5: "outer index = first axis"). These two functions convert
//! between the two for any number of axes, and check shapes both ways so a
//! snapshot is never silently transposed or truncated.

use std::fmt;

use serde_json::{Number, Value};

/// A position inside a nested array, printed as `[1][0]`.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct Path(pub Vec<usize>);

impl fmt::Display for Path {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.0.is_empty() {
            return f.write_str("the top level");
        }
        for i in &self.0 {
            write!(f, "[{i}]")?;
        }
        Ok(())
    }
}

/// Why a Q-map could not be nested or flattened.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum NestError {
    #[error("a Q-map needs at least one axis")]
    NoAxes,
    #[error("axis {axis} has no cells")]
    EmptyAxis { axis: usize },
    #[error("the product of the cell counts overflows usize")]
    Overflow,
    #[error("the flat Q-map has {got} values; the axes need {expected}")]
    Length { expected: usize, got: usize },
    #[error("Q value {index} is not finite; JSON cannot carry it")]
    NonFinite { index: usize },
    #[error("the array at {path} has {got} entries; the axis needs {expected}")]
    Shape {
        path: Path,
        expected: usize,
        got: usize,
    },
    #[error("expected an array at {path}")]
    NotArray { path: Path },
    #[error("expected a finite number at {path}")]
    NotNumber { path: Path },
}

fn total(cells: &[usize]) -> Result<usize, NestError> {
    if cells.is_empty() {
        return Err(NestError::NoAxes);
    }
    if let Some(axis) = cells.iter().position(|&c| c == 0) {
        return Err(NestError::EmptyAxis { axis });
    }
    cells
        .iter()
        .try_fold(1usize, |acc, &c| acc.checked_mul(c))
        .ok_or(NestError::Overflow)
}

/// Nests a flat row-major Q-map: `flat[i * cells[1] + j]` becomes
/// `value[i][j]` for two axes, and likewise for any `cells.len() >= 1`.
pub fn nest(flat: &[f64], cells: &[usize]) -> Result<Value, NestError> {
    let expected = total(cells)?;
    if flat.len() != expected {
        return Err(NestError::Length {
            expected,
            got: flat.len(),
        });
    }
    if let Some(index) = flat.iter().position(|x| !x.is_finite()) {
        return Err(NestError::NonFinite { index });
    }
    Ok(build(flat, cells))
}

fn build(flat: &[f64], cells: &[usize]) -> Value {
    match cells {
        [_] => Value::Array(
            flat.iter()
                // Finite values always convert; checked in `nest`.
                .map(|&x| Number::from_f64(x).map_or(Value::Null, Value::Number))
                .collect(),
        ),
        [n, rest @ ..] => {
            let stride = flat.len() / n;
            Value::Array(flat.chunks(stride).map(|c| build(c, rest)).collect())
        }
        [] => unreachable!("total() rejects zero axes"),
    }
}

/// The inverse of [`nest`]: checks that `value` has exactly the shape
/// `cells` and returns its numbers in row-major order.
pub fn flatten(value: &Value, cells: &[usize]) -> Result<Vec<f64>, NestError> {
    let n = total(cells)?;
    let mut out = Vec::with_capacity(n);
    let mut path = Path::default();
    walk(value, cells, &mut path, &mut out)?;
    Ok(out)
}

fn walk(
    value: &Value,
    cells: &[usize],
    path: &mut Path,
    out: &mut Vec<f64>,
) -> Result<(), NestError> {
    let Some((&n, rest)) = cells.split_first() else {
        let x = value
            .as_f64()
            .filter(|x| x.is_finite())
            .ok_or_else(|| NestError::NotNumber { path: path.clone() })?;
        out.push(x);
        return Ok(());
    };
    let items = value
        .as_array()
        .ok_or_else(|| NestError::NotArray { path: path.clone() })?;
    if items.len() != n {
        return Err(NestError::Shape {
            path: path.clone(),
            expected: n,
            got: items.len(),
        });
    }
    for (i, item) in items.iter().enumerate() {
        path.0.push(i);
        walk(item, rest, path, out)?;
        path.0.pop();
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use serde_json::json;

    #[test]
    fn one_axis() {
        let v = nest(&[1.0, 2.0, 3.0], &[3]).unwrap();
        assert_eq!(v, json!([1.0, 2.0, 3.0]));
        assert_eq!(flatten(&v, &[3]).unwrap(), [1.0, 2.0, 3.0]);
    }

    #[test]
    fn two_axes_first_is_outermost() {
        let flat: Vec<f64> = (0..6).map(f64::from).collect();
        let v = nest(&flat, &[2, 3]).unwrap();
        assert_eq!(v, json!([[0.0, 1.0, 2.0], [3.0, 4.0, 5.0]]));
        assert_eq!(flatten(&v, &[2, 3]).unwrap(), flat);
    }

    #[test]
    fn three_axes() {
        let flat: Vec<f64> = (0..24).map(f64::from).collect();
        let v = nest(&flat, &[2, 3, 4]).unwrap();
        assert_eq!(v[1][2][3], json!(23.0));
        assert_eq!(v[0][1][2], json!(6.0));
        assert_eq!(v[1][0][0], json!(12.0));
        assert_eq!(flatten(&v, &[2, 3, 4]).unwrap(), flat);
    }

    #[test]
    fn nest_errors() {
        assert_eq!(nest(&[], &[]), Err(NestError::NoAxes));
        assert_eq!(nest(&[], &[2, 0]), Err(NestError::EmptyAxis { axis: 1 }));
        assert_eq!(
            nest(&[0.0; 5], &[2, 3]),
            Err(NestError::Length {
                expected: 6,
                got: 5
            })
        );
        assert_eq!(
            nest(&[0.0, f64::NAN], &[2]),
            Err(NestError::NonFinite { index: 1 })
        );
        assert_eq!(nest(&[], &[usize::MAX, 2]), Err(NestError::Overflow));
    }

    #[test]
    fn flatten_errors() {
        let cells = [2, 2];
        let e = flatten(&json!([[1, 2], [3]]), &cells).unwrap_err();
        assert_eq!(
            e,
            NestError::Shape {
                path: Path(vec![1]),
                expected: 2,
                got: 1
            }
        );
        assert_eq!(
            e.to_string(),
            "the array at [1] has 1 entries; the axis needs 2"
        );
        assert_eq!(
            flatten(&json!([[1, 2], [3, 4], [5, 6]]), &cells).unwrap_err(),
            NestError::Shape {
                path: Path(vec![]),
                expected: 2,
                got: 3
            }
        );
        assert_eq!(
            flatten(&json!([1, 2]), &cells).unwrap_err(),
            NestError::NotArray {
                path: Path(vec![0])
            }
        );
        assert_eq!(
            flatten(&json!([[1, 2], [3, [4]]]), &cells).unwrap_err(),
            NestError::NotNumber {
                path: Path(vec![1, 1])
            }
        );
        assert_eq!(
            flatten(&json!([[1, 2], [3, null]]), &cells).unwrap_err(),
            NestError::NotNumber {
                path: Path(vec![1, 1])
            }
        );
        assert!(flatten(&json!({"a": 1}), &[1]).is_err());
        assert_eq!(flatten(&json!([]), &[]), Err(NestError::NoAxes));
        // Integers are numbers too.
        assert_eq!(
            flatten(&json!([[1, 2], [3, 4]]), &cells).unwrap(),
            [1.0, 2.0, 3.0, 4.0]
        );
    }

    fn shape_and_values() -> impl Strategy<Value = (Vec<usize>, Vec<f64>)> {
        proptest::collection::vec(1usize..5, 1..5).prop_flat_map(|cells| {
            let n: usize = cells.iter().product();
            (Just(cells), proptest::collection::vec(-1e6f64..1e6, n))
        })
    }

    proptest! {
        #[test]
        fn nest_then_flatten_is_identity((cells, flat) in shape_and_values()) {
            let v = nest(&flat, &cells).unwrap();
            // Survives the text form too, as it would on the wire.
            let text = serde_json::to_string(&v).unwrap();
            let back: Value = serde_json::from_str(&text).unwrap();
            prop_assert_eq!(flatten(&back, &cells).unwrap(), flat);
            // And the outer array has one entry per cell of the first axis.
            prop_assert_eq!(v.as_array().unwrap().len(), cells[0]);
        }
    }
}
