//! The deflection outputs in the grid LP ([`crate::limited::grid`]): each output's state at
//! every cell edge as LP columns, tied to the cell values by its exact zero-order hold,
//!
//! ```text
//! x_1 = Γ u_0,  x_{e+1} = Φ x_e + Γ u_e          (Φ = e^{Ah}, Γ = ∫_0^h e^{As} ds B)
//! −max (1 − margin) <= C x_e <= max (1 − margin)  (every edge e = 1..N)
//! ```
//!
//! and, for an output whose poles the rest-to-rest rows do not all cancel, Q more states after
//! the horizon under the final level (which scales with k: `u_final·k/|dy|`), `window/Q` apart.
//! Sparse rows (order² + order per edge) instead of the dense convolution of the step response:
//! Clarabel factors them in a fraction of the time. The bound holds at the edges only; the
//! caller checks the grid command at its true extrema and tightens `margin` where a cell
//! bulges past it.

use nalgebra::{DMatrix, DVector, RowDVector};

use super::output::Output;

/// Most states after the horizon per output.
const MAX_POST: usize = 200;

struct Block {
    order: usize,
    first: usize,
    cell: (DMatrix<f64>, DVector<f64>),
    post: Option<(DMatrix<f64>, DVector<f64>, usize)>,
    c: RowDVector<f64>,
    max: f64,
}

impl Block {
    fn nodes(&self, cells: usize) -> usize {
        cells + self.post.as_ref().map_or(0, |p| p.2)
    }
}

/// The state columns of every output for one horizon.
pub(crate) struct States {
    cells: usize,
    blocks: Vec<Block>,
}

impl States {
    /// The columns after `first_col` for `outputs` on `cells` cells of `horizon`.
    pub fn new(outputs: &[Output], horizon: f64, cells: usize, first_col: usize) -> States {
        let h = horizon / cells as f64;
        let mut col = first_col;
        let blocks = outputs
            .iter()
            .map(|o| {
                let z = o.ss.zoh(h);
                let post = (!o.settles).then(|| {
                    let q = ((o.window / o.spacing).ceil() as usize).clamp(1, MAX_POST);
                    let zp = o.ss.zoh(o.window / q as f64);
                    (zp.phi, zp.gamma, q)
                });
                let b = Block {
                    order: o.ss.order(),
                    first: col,
                    cell: (z.phi, z.gamma),
                    post,
                    c: o.ss.c.clone(),
                    max: o.max,
                };
                col += b.nodes(cells) * b.order;
                b
            })
            .collect();
        States { cells, blocks }
    }

    /// Number of state columns.
    pub fn columns(&self) -> usize {
        self.blocks
            .iter()
            .map(|b| b.nodes(self.cells) * b.order)
            .sum()
    }

    /// Number of dynamics rows (one per state column).
    pub fn rows(&self) -> usize {
        self.columns()
    }

    /// The dynamics rows `x_{e+1} − Φ x_e − Γ u_e = 0` (rows numbered from 0), u_e in column
    /// e; after the horizon Γ multiplies the final level, `per_k` times column `kcol`.
    pub fn dynamics(&self, push: &mut dyn FnMut(usize, usize, f64), kcol: usize, per_k: f64) {
        let mut row = 0;
        for b in &self.blocks {
            let x = |node: usize, i: usize| b.first + (node - 1) * b.order + i;
            let total = b.nodes(self.cells);
            for node in 1..=total {
                let (phi, gamma) = if node <= self.cells {
                    (&b.cell.0, &b.cell.1)
                } else {
                    let p = b.post.as_ref().expect("post nodes have their hold");
                    (&p.0, &p.1)
                };
                for i in 0..b.order {
                    push(row + i, x(node, i), 1.0);
                    if node > 1 {
                        for j in 0..b.order {
                            push(row + i, x(node - 1, j), -phi[(i, j)]);
                        }
                    }
                    if node <= self.cells {
                        push(row + i, node - 1, -gamma[i]);
                    } else {
                        push(row + i, kcol, -gamma[i] * per_k);
                    }
                }
                row += b.order;
            }
        }
    }

    /// The bound rows `±C x_e <= max (1 − margin)`, two per node (rows numbered from 0).
    pub fn bounds(&self, push: &mut dyn FnMut(usize, usize, f64)) {
        let mut row = 0;
        for b in &self.blocks {
            for node in 1..=b.nodes(self.cells) {
                for (i, &c) in b.c.iter().enumerate() {
                    let col = b.first + (node - 1) * b.order + i;
                    push(row, col, c);
                    push(row + 1, col, -c);
                }
                row += 2;
            }
        }
    }

    /// The right-hand sides of [`Self::bounds`], in its order.
    pub fn bound_rhs(&self, margin: f64) -> Vec<f64> {
        self.blocks
            .iter()
            .flat_map(|b| std::iter::repeat_n(b.max * (1.0 - margin), 2 * b.nodes(self.cells)))
            .collect()
    }
}
