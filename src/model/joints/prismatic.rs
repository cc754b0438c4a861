//! Prismatic joint, in the plane and in space: the child slides along an axis n_A fixed on the
//! parent without turning relative to it. All its functions are at most quadratic, so their
//! mid-point Jacobians are exact discrete Jacobians.

use crate::math::quadratic::Quadratic;
use crate::model::holonomic::QuadraticConstraint;
use crate::model::joints::spatial::difference;

/// Prismatic joint along the parent's axis n_A between the points x_A (parent) and x_B (child):
/// the offset stays on the axis, (x_B − x_A)·m_k^A = 0 for the parent's vectors m_k^A ⟂ n_A
/// (one in the plane, two in space), and the relative orientation stays as it was (each given
/// product u_A·u_B keeps its initial value c: one in the plane, three in space). With a slide
/// coordinate s (its index), one more row ties it to the offset: s − (x_B − x_A)·n_A = 0.
pub fn prismatic(
    name: &str,
    a: &[Quadratic],
    b: &[Quadratic],
    axis_a: &[Quadratic],
    normals_a: &[&[Quadratic]],
    orientation: &[(Vec<Quadratic>, Vec<Quadratic>, f64)],
    slide: Option<usize>,
) -> QuadraticConstraint {
    let offset = difference(b, a);
    let mut functions: Vec<Quadratic> = normals_a
        .iter()
        .map(|m| Quadratic::dot(&offset, m))
        .collect();
    for (da, db, c) in orientation {
        functions.push(Quadratic::dot(da, db).plus(&Quadratic::constant(-c)));
    }
    if let Some(s) = slide {
        functions.push(
            Quadratic::coordinate(s, 1.0).plus(&Quadratic::dot(&offset, axis_a).scaled(-1.0)),
        );
    }
    QuadraticConstraint {
        name: format!("{name} (prismatic)"),
        functions,
    }
}
