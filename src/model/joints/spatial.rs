//! Spatial joints as constraints between points and directions given as affine functions of q
//! (body-fixed points and vectors of director bodies, or fixed in the ground). All of them are
//! at most quadratic, so their mid-point Jacobians are exact discrete Jacobians.

use crate::math::quadratic::Quadratic;
use crate::model::holonomic::QuadraticConstraint;

/// a − b, component by component.
pub fn difference(a: &[Quadratic], b: &[Quadratic]) -> Vec<Quadratic> {
    a.iter()
        .zip(b)
        .map(|(x, y)| x.clone().plus(&y.clone().scaled(-1.0)))
        .collect()
}

/// Spherical joint: x_A − x_B = 0 (three equations).
pub fn spherical(name: &str, a: &[Quadratic], b: &[Quadratic]) -> QuadraticConstraint {
    QuadraticConstraint {
        name: format!("{name} (spherical)"),
        functions: difference(a, b),
    }
}

/// Revolute joint about an axis: the points coincide and the axis n_A of the first body stays
/// perpendicular to two vectors m_B1, m_B2 of the second that are perpendicular to its axis
/// (n_A·m_B1 = n_A·m_B2 = 0), five equations in all.
pub fn revolute_axis(
    name: &str,
    a: &[Quadratic],
    b: &[Quadratic],
    axis_a: &[Quadratic],
    normals_b: [&[Quadratic]; 2],
) -> QuadraticConstraint {
    let mut functions = difference(a, b);
    functions.push(Quadratic::dot(axis_a, normals_b[0]));
    functions.push(Quadratic::dot(axis_a, normals_b[1]));
    QuadraticConstraint {
        name: format!("{name} (revolute)"),
        functions,
    }
}
