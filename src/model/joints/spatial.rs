//! Spatial joints as constraints between points and directions given as affine functions of q
//! (body-fixed points and vectors of director bodies, or fixed in the ground). All of them are
//! at most quadratic, so their mid-point Jacobians are exact discrete Jacobians.

use crate::math::quadratic::Quadratic;
use crate::model::holonomic::QuadraticConstraint;

fn difference(a: &[Quadratic], b: &[Quadratic]) -> Vec<Quadratic> {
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

/// Prismatic joint along the parent's axis n_A: the relative orientation stays as it was
/// (three products d_i^A·d_j^B keep their initial values c_ij) and the offset x_B − x_A stays
/// on the axis ((x_B − x_A)·m_k^A = 0 for two vectors m_k^A ⟂ n_A), five equations; with a
/// slide coordinate s (its index), a sixth ties it to the offset: s − (x_B − x_A)·n_A = 0.
pub fn prismatic(
    name: &str,
    a: &[Quadratic],
    b: &[Quadratic],
    axis_a: &[Quadratic],
    normals_a: [&[Quadratic]; 2],
    orientation: &[(Vec<Quadratic>, Vec<Quadratic>, f64)],
    slide: Option<usize>,
) -> QuadraticConstraint {
    let offset = difference(b, a);
    let mut functions = vec![
        Quadratic::dot(&offset, normals_a[0]),
        Quadratic::dot(&offset, normals_a[1]),
    ];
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
