//! How a [`SparseMdp`](super::SparseMdp) stores its transitions: the probabilities as
//! `f64`s or as byte indices into a table of the distinct values, the successors as
//! indices or as `i16` differences from their state, and the one row expectation every
//! sweep is made of, monomorphised per storage pair (`with_layout!`).

/// The stored probabilities of a [`SparseMdp`]: the `f64`s themselves, or, when the
/// transitions use at most [`TABLE_SIZE`] distinct values (gridworlds and the highway
/// use a handful), one byte per transition indexing a table of those values. The table
/// holds the exact `f64`s, so every sum is bit-identical either way; a byte instead of
/// eight cuts a sweep's memory traffic from 12 to 5 bytes per transition, which is what
/// bounds a sweep once the rows no longer fit in the caches.
#[derive(Debug, Clone, PartialEq)]
pub(super) enum Probabilities {
    Values(Vec<f64>),
    Table {
        values: Box<[f64; TABLE_SIZE]>,
        index: Vec<u8>,
    },
}

/// Most distinct probabilities a [`SparseMdp`] stores as byte indices.
pub const TABLE_SIZE: usize = 256;

impl Probabilities {
    /// The table form when `prob` has at most [`TABLE_SIZE`] distinct values (told apart
    /// by their bits, so `0.0` and `-0.0` stay distinct), else the values as they are.
    pub(super) fn new(prob: Vec<f64>) -> Probabilities {
        let mut values = Box::new([0.0; TABLE_SIZE]);
        let mut seen: std::collections::HashMap<u64, u8> = std::collections::HashMap::new();
        let mut index = Vec::with_capacity(prob.len());
        for &p in &prob {
            let next = seen.len();
            let i = match seen.get(&p.to_bits()) {
                Some(&i) => i,
                None if next < TABLE_SIZE => {
                    // `next` < 256 fits in a byte.
                    let i = next as u8;
                    values[next] = p;
                    seen.insert(p.to_bits(), i);
                    i
                }
                None => return Probabilities::Values(prob),
            };
            index.push(i);
        }
        Probabilities::Table { values, index }
    }

    /// The probability of entry `k`.
    #[inline(always)]
    pub(super) fn get(&self, k: usize) -> f64 {
        match self {
            Probabilities::Values(p) => p[k],
            Probabilities::Table { values, index } => values[usize::from(index[k])],
        }
    }

    /// Bytes stored per transition.
    pub(super) fn bytes_per_entry(&self) -> usize {
        match self {
            Probabilities::Values(_) => 8,
            Probabilities::Table { .. } => 1,
        }
    }
}

/// The stored successor states of a [`SparseMdp`]: each as its index, or, when every
/// successor is within `i16` of its own state (a gridworld's neighbours, every state of
/// an MDP of at most 32,768 states), as that difference: 2 bytes a transition instead of 4.
#[derive(Debug, Clone, PartialEq)]
pub(super) enum Successors {
    Index(Vec<u32>),
    Delta(Vec<i16>),
}

impl Successors {
    /// The difference form when every successor fits it, else the indices as they are.
    pub(super) fn new(next: Vec<u32>, row_start: &[u32], actions: usize) -> Successors {
        let mut delta = Vec::with_capacity(next.len());
        for (pair, w) in row_start.windows(2).enumerate() {
            let s = (pair / actions) as i64;
            for &n in &next[w[0] as usize..w[1] as usize] {
                match i16::try_from(i64::from(n) - s) {
                    Ok(d) => delta.push(d),
                    Err(_) => return Successors::Index(next),
                }
            }
        }
        Successors::Delta(delta)
    }

    pub(super) fn len(&self) -> usize {
        match self {
            Successors::Index(n) => n.len(),
            Successors::Delta(d) => d.len(),
        }
    }

    /// The successor of entry `k`, a transition of state `s`.
    #[inline(always)]
    pub(super) fn get(&self, k: usize, s: usize) -> usize {
        match self {
            Successors::Index(n) => n[k] as usize,
            Successors::Delta(d) => s.wrapping_add_signed(isize::from(d[k])),
        }
    }

    pub(super) fn bytes_per_entry(&self) -> usize {
        match self {
            Successors::Index(_) => 4,
            Successors::Delta(_) => 2,
        }
    }
}

/// How a sweep reads the stored successors: a slice of elements and the state an element
/// of a row of state `s` stands for. Monomorphised per storage form.
pub(super) trait Targets: Copy + Sync {
    /// The element stored per transition.
    type Elem: Copy;
    /// All stored elements, in entry order.
    fn elems(&self) -> &[Self::Elem];
    /// The successor state an element of a row of state `s` stands for.
    fn at(self, e: Self::Elem, s: usize) -> usize;
}

/// Successors stored as indices.
#[derive(Clone, Copy)]
pub(super) struct Indices<'a>(pub(super) &'a [u32]);

impl Targets for Indices<'_> {
    type Elem = u32;
    #[inline(always)]
    fn elems(&self) -> &[u32] {
        self.0
    }
    #[inline(always)]
    fn at(self, e: u32, _s: usize) -> usize {
        e as usize
    }
}

/// Successors stored as their difference from the row's state.
#[derive(Clone, Copy)]
pub(super) struct Deltas<'a>(pub(super) &'a [i16]);

impl Targets for Deltas<'_> {
    type Elem = i16;
    #[inline(always)]
    fn elems(&self) -> &[i16] {
        self.0
    }
    #[inline(always)]
    fn at(self, e: i16, s: usize) -> usize {
        s.wrapping_add_signed(isize::from(e))
    }
}

/// How a sweep reads the stored probabilities: a slice of elements and the probability
/// of one element. Monomorphised per storage form, so the inner loops have no branch on it.
pub(super) trait Lookup: Copy + Sync {
    /// The element stored per transition.
    type Elem: Copy;
    /// All stored elements, in entry order.
    fn elems(&self) -> &[Self::Elem];
    /// The probability an element stands for.
    fn at(self, e: Self::Elem) -> f64;
}

/// The probabilities stored as `f64`s.
#[derive(Clone, Copy)]
pub(super) struct Direct<'a>(pub(super) &'a [f64]);

impl Lookup for Direct<'_> {
    type Elem = f64;
    #[inline(always)]
    fn elems(&self) -> &[f64] {
        self.0
    }
    #[inline(always)]
    fn at(self, e: f64) -> f64 {
        e
    }
}

/// The probabilities stored as byte indices into a table of [`TABLE_SIZE`] values (a
/// byte cannot index past it, so the lookup has no bounds check).
#[derive(Clone, Copy)]
pub(super) struct Indexed<'a> {
    pub(super) values: &'a [f64; TABLE_SIZE],
    pub(super) index: &'a [u8],
}

impl Lookup for Indexed<'_> {
    type Elem = u8;
    #[inline(always)]
    fn elems(&self) -> &[u8] {
        self.index
    }
    #[inline(always)]
    fn at(self, e: u8) -> f64 {
        self.values[usize::from(e)]
    }
}

/// Run `$body` with `$l` bound to the [`Lookup`] of the probabilities `$probs`.
macro_rules! with_lookup {
    ($probs:expr, $l:ident => $body:expr) => {
        match $probs {
            Probabilities::Values(p) => {
                let $l = Direct(p);
                $body
            }
            Probabilities::Table { values, index } => {
                let $l = Indexed { values, index };
                $body
            }
        }
    };
}

/// Run `$body` with `$t` bound to the [`Targets`] of `$mdp`'s successors and `$l` to the
/// [`Lookup`] of its probabilities: one monomorphised copy per storage pair.
macro_rules! with_layout {
    ($mdp:expr, $t:ident, $l:ident => $body:expr) => {
        match &$mdp.next {
            Successors::Index(n) => {
                let $t = Indices(n);
                with_lookup!(&$mdp.prob, $l => $body)
            }
            Successors::Delta(d) => {
                let $t = Deltas(d);
                with_lookup!(&$mdp.prob, $l => $body)
            }
        }
    };
}

/// `sum_k prob[k] v[next[k]]` over one row of state `s`, summed from 0 in stored order.
/// Rows of up to eight entries (the highway's and a gridworld's) take an unrolled path: one
/// predictable branch on the length instead of a loop whose exit mispredicts; the sum is
/// the same.
#[inline(always)]
pub(super) fn expect_row<T: Targets, L: Lookup>(
    targets: T,
    probs: L,
    range: std::ops::Range<usize>,
    s: usize,
    v: &[f64],
) -> f64 {
    #[inline(always)]
    fn fixed<const N: usize, T: Targets, L: Lookup>(
        targets: T,
        probs: L,
        range: std::ops::Range<usize>,
        s: usize,
        v: &[f64],
    ) -> f64 {
        let next = &targets.elems()[range.clone()];
        let prob = &probs.elems()[range];
        let (Ok(n), Ok(p)) = (
            <&[T::Elem; N]>::try_from(next),
            <&[L::Elem; N]>::try_from(prob),
        ) else {
            unreachable!("rows of {N} entries")
        };
        expect_fixed(targets, probs, n, p, s, v)
    }
    match range.len() {
        1 => fixed::<1, T, L>(targets, probs, range, s, v),
        2 => fixed::<2, T, L>(targets, probs, range, s, v),
        3 => fixed::<3, T, L>(targets, probs, range, s, v),
        4 => fixed::<4, T, L>(targets, probs, range, s, v),
        5 => fixed::<5, T, L>(targets, probs, range, s, v),
        6 => fixed::<6, T, L>(targets, probs, range, s, v),
        7 => fixed::<7, T, L>(targets, probs, range, s, v),
        8 => fixed::<8, T, L>(targets, probs, range, s, v),
        _ => {
            let next = &targets.elems()[range.clone()];
            let prob = &probs.elems()[range];
            let mut e = 0.0;
            for (&n, &p) in next.iter().zip(prob) {
                e += probs.at(p) * v[targets.at(n, s)];
            }
            e
        }
    }
}

/// [`expect_row`] of a row of exactly `N` entries, its successors `n` and probabilities `p`
/// (of state `s`): the same sum, from 0 in stored order.
#[inline(always)]
pub(super) fn expect_fixed<const N: usize, T: Targets, L: Lookup>(
    targets: T,
    probs: L,
    n: &[T::Elem; N],
    p: &[L::Elem; N],
    s: usize,
    v: &[f64],
) -> f64 {
    let mut e = 0.0;
    for k in 0..N {
        e += probs.at(p[k]) * v[targets.at(n[k], s)];
    }
    e
}

pub(super) use with_layout;
pub(super) use with_lookup;
