//! Transfer functions the reference comparisons share: nodes at different positions for colour and
//! opacity, and steps.

use tetray::transfer::{ColorNode, OpacityNode, TransferFunction};

/// A transfer function from `(u, rgb)` colour nodes and `(u, opacity)` opacity nodes.
pub fn tf(color: &[(f64, [f64; 3])], opacity: &[(f64, f64)]) -> TransferFunction {
    TransferFunction::new(
        color.iter().map(|&(u, rgb)| ColorNode { u, rgb }).collect(),
        opacity.iter().map(|&(u, opacity)| OpacityNode { u, opacity }).collect(),
    )
    .expect("valid transfer function")
}

/// Colour and opacity nodes at different positions, end values held outside them.
pub fn tf_spread() -> TransferFunction {
    tf(
        &[(0.0, [0.1, 0.2, 0.9]), (0.35, [0.9, 0.3, 0.1]), (0.8, [0.2, 0.9, 0.3]), (1.0, [1.0, 1.0, 0.5])],
        &[(0.1, 0.2), (0.5, 2.0), (0.65, 0.5), (0.95, 3.0)],
    )
}

/// Steps in colour (at 0.45) and in opacity (at 0.6).
pub fn tf_steps() -> TransferFunction {
    tf(
        &[(0.0, [0.2, 0.6, 0.9]), (0.45, [0.3, 0.5, 0.8]), (0.45, [1.0, 0.4, 0.1]), (1.0, [0.9, 0.9, 0.2])],
        &[(0.0, 0.1), (0.6, 0.8), (0.6, 2.5), (1.0, 1.5)],
    )
}
