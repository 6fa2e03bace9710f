//! The reward network of deep maximum entropy IRL: a small multilayer perceptron
//! `f_theta: R^k -> R` with `tanh` hidden layers and a linear output, its gradient by
//! back-propagation, and Adam.
//!
//! A documented module rather than a crate: the network is at most a few thousand
//! parameters evaluated on at most a few hundred thousand rows per step, which a plain
//! loop does in milliseconds, and a tensor crate would add its compile time on two cores
//! for kernels this size cannot use (the measurement is in `host/Cargo.toml`, beside the
//! dependencies).

use hwirl_core::simulator::Rng;
use serde::Serialize;

/// A multilayer perceptron: layer `l` maps `sizes[l]` inputs to `sizes[l + 1]` outputs,
/// `tanh` on every layer but the last, which is linear with one output; with `skip`, the
/// output also adds a linear function of the input, `f_theta(x) = w . x + g(x)`, so the
/// network expresses every linear reward exactly (a linear reward is what linear maximum
/// entropy IRL learns, and with a zero-initialized output layer it starts as one).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Mlp {
    /// Units per layer, the input first and the output (1) last.
    pub sizes: Vec<usize>,
    /// Whether the output adds the linear skip connection `w . x` (only with at least one
    /// hidden layer: without one the network is linear already).
    pub skip: bool,
    /// Every parameter, layer by layer: the weights (row-major, one row per output
    /// unit), then the biases; then, with `skip`, the skip connection's `sizes[0]`
    /// weights.
    pub theta: Vec<f64>,
}

/// Per-layer activations kept by the forward pass for the backward pass.
#[derive(Debug, Default)]
pub(crate) struct Scratch {
    acts: Vec<Vec<f64>>,
    delta: Vec<f64>,
    next: Vec<f64>,
}

impl Mlp {
    /// A network with `input` inputs and `hidden` units in each of `layers` hidden layers,
    /// weights drawn uniformly in `+-sqrt(6 / (fan_in + fan_out))` (Glorot and Bengio,
    /// 2010) from `rng`, the output layer's then multiplied by `output_scale` (0: the
    /// network starts as the zero reward), biases and skip weights 0. `skip` adds the
    /// linear skip connection when `layers > 0`.
    pub fn new(
        input: usize,
        layers: usize,
        hidden: usize,
        skip: bool,
        output_scale: f64,
        rng: &mut Rng,
    ) -> Mlp {
        let mut sizes = vec![input];
        sizes.extend(std::iter::repeat_n(hidden, layers));
        sizes.push(1);
        let mut theta = Vec::new();
        for l in 0..sizes.len() - 1 {
            let (n_in, n_out) = (sizes[l], sizes[l + 1]);
            let a = (6.0 / (n_in + n_out) as f64).sqrt();
            let scale = if l + 2 == sizes.len() {
                output_scale
            } else {
                1.0
            };
            theta.extend((0..n_in * n_out).map(|_| scale * a * (2.0 * rng.next_f64() - 1.0)));
            theta.extend(std::iter::repeat_n(0.0, n_out));
        }
        let skip = skip && layers > 0;
        if skip {
            theta.extend(std::iter::repeat_n(0.0, input));
        }
        Mlp { sizes, skip, theta }
    }

    /// Where the skip connection's weights start in `theta`.
    fn skip_start(&self) -> usize {
        self.theta.len() - if self.skip { self.sizes[0] } else { 0 }
    }

    /// The skip connection's weights in `theta` (empty without one).
    pub(crate) fn skip_range(&self) -> std::ops::Range<usize> {
        self.skip_start()..self.theta.len()
    }

    /// Number of parameters.
    pub fn len(&self) -> usize {
        self.theta.len()
    }

    /// Whether the network has no parameters (never: it has at least the output's bias).
    pub fn is_empty(&self) -> bool {
        self.theta.is_empty()
    }

    /// Whether parameter `i` is a weight of the non-linear part (not a bias, not the skip
    /// connection): L2 applies to these only, so a large L2 leaves the linear reward of the
    /// skip connection free and shrinks the rest towards 0.
    pub(crate) fn weight_mask(&self) -> Vec<bool> {
        let mut mask = Vec::with_capacity(self.len());
        for l in 0..self.sizes.len() - 1 {
            let (n_in, n_out) = (self.sizes[l], self.sizes[l + 1]);
            mask.extend(std::iter::repeat_n(true, n_in * n_out));
            mask.extend(std::iter::repeat_n(false, n_out));
        }
        mask.resize(self.len(), false);
        mask
    }

    /// `f_theta(x)`, keeping every layer's activation in `scratch`.
    pub(crate) fn forward(&self, x: &[f64], scratch: &mut Scratch) -> f64 {
        let layers = self.sizes.len() - 1;
        scratch.acts.resize_with(layers + 1, Vec::new);
        scratch.acts[0].clear();
        scratch.acts[0].extend_from_slice(x);
        let mut at = 0;
        for l in 0..layers {
            let (n_in, n_out) = (self.sizes[l], self.sizes[l + 1]);
            let (w, rest) = self.theta[at..].split_at(n_in * n_out);
            let b = &rest[..n_out];
            at += n_in * n_out + n_out;
            let (done, todo) = scratch.acts.split_at_mut(l + 1);
            let (input, out) = (&done[l], &mut todo[0]);
            out.clear();
            out.extend(w.chunks_exact(n_in).zip(b).map(|(row, &bias)| {
                let z = bias + row.iter().zip(input).map(|(a, b)| a * b).sum::<f64>();
                if l + 1 < layers { z.tanh() } else { z }
            }));
        }
        let out = scratch.acts[layers][0];
        if self.skip {
            let w = &self.theta[self.skip_start()..];
            out + w.iter().zip(x).map(|(a, b)| a * b).sum::<f64>()
        } else {
            out
        }
    }

    /// `f_theta(x)`.
    pub fn value(&self, x: &[f64]) -> f64 {
        self.forward(x, &mut Scratch::default())
    }

    /// Add `coef * d f_theta(x) / d theta` to `grad`, for the `x` of the last
    /// [`Mlp::forward`] into `scratch`.
    pub(crate) fn backward(&self, coef: f64, grad: &mut [f64], scratch: &mut Scratch) {
        let layers = self.sizes.len() - 1;
        if self.skip {
            let start = self.skip_start();
            grad[start..]
                .iter_mut()
                .zip(&scratch.acts[0])
                .for_each(|(g, &a)| *g += coef * a);
        }
        // Offsets of each layer's parameters.
        let mut starts = Vec::with_capacity(layers);
        let mut at = 0;
        for l in 0..layers {
            starts.push(at);
            at += self.sizes[l] * self.sizes[l + 1] + self.sizes[l + 1];
        }
        // d out / d z of the output layer (linear): coef.
        scratch.delta.clear();
        scratch.delta.push(coef);
        for l in (0..layers).rev() {
            let (n_in, n_out) = (self.sizes[l], self.sizes[l + 1]);
            let start = starts[l];
            let input = &scratch.acts[l];
            let (gw, gb) = grad[start..start + n_in * n_out + n_out].split_at_mut(n_in * n_out);
            for (o, &d) in scratch.delta.iter().enumerate() {
                gb[o] += d;
                gw[o * n_in..(o + 1) * n_in]
                    .iter_mut()
                    .zip(input)
                    .for_each(|(g, &a)| *g += d * a);
            }
            if l == 0 {
                break;
            }
            // Back through the weights and the tanh of layer l's input (layer l - 1's
            // output): d a = W^T delta, d z = d a (1 - a^2).
            let w = &self.theta[start..start + n_in * n_out];
            scratch.next.clear();
            scratch.next.resize(n_in, 0.0);
            for (o, &d) in scratch.delta.iter().enumerate() {
                scratch
                    .next
                    .iter_mut()
                    .zip(&w[o * n_in..(o + 1) * n_in])
                    .for_each(|(n, &wi)| *n += d * wi);
            }
            scratch
                .next
                .iter_mut()
                .zip(input)
                .for_each(|(n, &a)| *n *= 1.0 - a * a);
            std::mem::swap(&mut scratch.delta, &mut scratch.next);
        }
    }
}

/// Adam (Kingma and Ba, 2015) with its usual `beta1 = 0.9`, `beta2 = 0.999`, `eps = 1e-8`.
#[derive(Debug, Clone)]
pub(crate) struct Adam {
    rate: f64,
    m: Vec<f64>,
    v: Vec<f64>,
    t: i32,
}

impl Adam {
    /// Adam for `n` parameters with step size `rate`.
    pub(crate) fn new(n: usize, rate: f64) -> Adam {
        Adam {
            rate,
            m: vec![0.0; n],
            v: vec![0.0; n],
            t: 0,
        }
    }

    /// One step of `theta` against `grad` (a gradient of what is minimized).
    pub(crate) fn step(&mut self, theta: &mut [f64], grad: &[f64]) {
        const B1: f64 = 0.9;
        const B2: f64 = 0.999;
        self.t = self.t.saturating_add(1);
        let (c1, c2) = (1.0 - B1.powi(self.t), 1.0 - B2.powi(self.t));
        for (((x, &g), m), v) in theta.iter_mut().zip(grad).zip(&mut self.m).zip(&mut self.v) {
            *m = B1 * *m + (1.0 - B1) * g;
            *v = B2 * *v + (1.0 - B2) * g * g;
            *x -= self.rate * (*m / c1) / ((*v / c2).sqrt() + 1e-8);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The back-propagated gradient equals central finite differences of `f_theta`.
    #[test]
    fn backward_matches_finite_differences() {
        let mut rng = Rng::new(4);
        let mut net = Mlp::new(3, 2, 5, true, 0.5, &mut rng);
        // Non-zero skip weights, so their gradient is checked at a general point.
        let n = net.len();
        net.theta[n - 3..].copy_from_slice(&[0.4, -0.2, 0.9]);
        let x = [0.3, -1.2, 0.7];
        let mut grad = vec![0.0; net.len()];
        let mut s = Scratch::default();
        net.forward(&x, &mut s);
        net.backward(2.0, &mut grad, &mut s);
        for (i, &g) in grad.iter().enumerate() {
            let h = 1e-6;
            let mut up = net.clone();
            up.theta[i] += h;
            let mut down = net.clone();
            down.theta[i] -= h;
            let fd = 2.0 * (up.value(&x) - down.value(&x)) / (2.0 * h);
            assert!(
                (g - fd).abs() <= 1e-7 * fd.abs().max(1.0),
                "parameter {i}: {g} vs {fd}"
            );
        }
        assert_eq!(net.sizes, [3, 5, 5, 1]);
        assert_eq!(net.len(), 3 * 5 + 5 + 5 * 5 + 5 + 5 + 1 + 3);
        assert_eq!(
            net.weight_mask().iter().filter(|&&w| w).count(),
            15 + 25 + 5
        );
    }

    /// With the output layer scaled to 0 and the skip connection, the network starts as
    /// the zero reward and its skip connection adds `w . x`; without hidden layers there
    /// is no skip connection.
    #[test]
    fn skip_connection_and_zero_output_layer() {
        let mut rng = Rng::new(4);
        let mut net = Mlp::new(2, 1, 4, true, 0.0, &mut rng);
        let x = [0.5, -2.0];
        assert_eq!(net.value(&x), 0.0);
        let n = net.len();
        net.theta[n - 2..].copy_from_slice(&[3.0, 1.0]);
        assert_eq!(net.value(&x), 3.0 * 0.5 - 2.0);
        assert!(!Mlp::new(2, 0, 4, true, 1.0, &mut rng).skip);
    }

    /// Adam drives a quadratic to its minimum.
    #[test]
    fn adam_minimizes_a_quadratic() {
        let mut x = vec![3.0, -2.0];
        let mut adam = Adam::new(2, 0.1);
        for _ in 0..2000 {
            let g: Vec<f64> = x.iter().map(|v| 2.0 * (v - 1.0)).collect();
            adam.step(&mut x, &g);
        }
        assert!(x.iter().all(|v| (v - 1.0).abs() < 1e-3), "{x:?}");
    }
}
