//! The trajectory CSV: one drive as `t,lane,d1,d2,d3,action` rows under that header, the
//! one definition of the text that `hwirl drive --csv` writes, `hwirl train --demo`
//! reads, and the firmware serves as its recorded drive (SMP file group,
//! [`crate::wire::smp::file`]).
//!
//! A row is `t` in decimal (counting from 0 by one), then the lane, the three distances and
//! the action, one digit each, and a newline. Every field but `t` has one digit, so the byte
//! offset of any row is known without rendering the rows before it ([`csv_len`]): the
//! firmware serves any byte range of the file ([`read_csv`]) from its record of steps,
//! without holding the text.
//!
//! ```
//! use hwirl_core::highway::{Action, Lane, State};
//! use hwirl_core::trajectory::{HEADER, csv_len, read_csv, row};
//!
//! let s = State::new(Lane::from_index(2).unwrap(), [9, 4, 0]).unwrap();
//! let a = Action::from_index(3).unwrap();
//! let mut r = [0u8; 32];
//! let n = row(12, s, a, &mut r);
//! assert_eq!(&r[..n], b"12,2,9,4,0,3\n");
//!
//! // The whole file of two steps, read in chunks of 7 bytes.
//! let steps = [(s, a), (s, a)];
//! let len = csv_len(2);
//! let mut file = [0u8; 64];
//! let mut off = 0;
//! while off < len {
//!     off += read_csv(2, |i| steps[i], off, &mut file[off..(off + 7).min(len)]);
//! }
//! assert_eq!(&file[..len], b"t,lane,d1,d2,d3,action\n0,2,9,4,0,3\n1,2,9,4,0,3\n");
//! assert!(file.starts_with(HEADER.as_bytes()));
//! ```

use crate::highway::{Action, State};

/// The column names, in order.
pub const COLUMNS: [&str; 6] = ["t", "lane", "d1", "d2", "d3", "action"];

/// The header line, newline included.
pub const HEADER: &str = "t,lane,d1,d2,d3,action\n";

/// Bytes of a row after `t`: `,lane,d1,d2,d3,action` and the newline.
const TAIL_LEN: usize = 11;

/// The longest row: a 10-digit `t` and the tail.
pub const MAX_ROW_LEN: usize = 10 + TAIL_LEN;

/// Decimal digits of `t`.
const fn digits(t: u64) -> usize {
    // At most 20 digits: no overflow.
    let (mut n, mut rest) = (1usize, t / 10);
    while rest > 0 {
        n = n.wrapping_add(1);
        rest /= 10;
    }
    n
}

/// Bytes of row `t`.
pub const fn row_len(t: u64) -> usize {
    digits(t).wrapping_add(TAIL_LEN)
}

/// Write row `t` (the state the ego was in and the action it took) into `out`; returns its
/// length, or 0 when `out` is shorter than [`row_len`] (nothing is written then).
pub fn row(t: u64, state: State, action: Action, out: &mut [u8]) -> usize {
    let n = row_len(t);
    let Some(out) = out.get_mut(..n) else {
        return 0;
    };
    let [d1, d2, d3] = state.distances();
    let tail = [state.lane().index(), d1, d2, d3, action.index()];
    let (t_digits, rest) = out.split_at_mut(digits(t));
    let mut v = t;
    for b in t_digits.iter_mut().rev() {
        *b = b'0'.wrapping_add((v % 10) as u8);
        v /= 10;
    }
    for (pair, x) in rest.chunks_exact_mut(2).zip(tail) {
        if let [comma, digit] = pair {
            *comma = b',';
            // Every field of the tail is one digit (lanes and actions 0..=4, distances 0..=9).
            *digit = b'0'.wrapping_add(x % 10);
        }
    }
    if let Some(last) = rest.last_mut() {
        *last = b'\n';
    }
    n
}

/// Bytes of rows `0..t`: the sum of their lengths, in closed form.
/// (Saturating: no length of a real file comes near `usize::MAX`.)
const fn rows_len(t: u64) -> usize {
    // Each decade of `t` (1-digit rows 0..10, 2-digit 10..100, ...) is counted whole or
    // up to `t`.
    let (mut total, mut lo, mut width) = ((t as usize).saturating_mul(TAIL_LEN), 0u64, 1usize);
    while lo < t {
        let hi = if lo == 0 { 10 } else { lo.saturating_mul(10) };
        let end = if hi < t { hi } else { t };
        // `lo < end`: no underflow.
        total = total.saturating_add(((end.wrapping_sub(lo)) as usize).saturating_mul(width));
        lo = hi;
        width = width.wrapping_add(1);
    }
    total
}

/// Bytes of the CSV of `rows` steps, the header included.
pub const fn csv_len(rows: usize) -> usize {
    HEADER.len().saturating_add(rows_len(rows as u64))
}

/// The first row at or after byte `off` of the rows' part (`off` past the header), and that
/// row's start: a binary search over [`rows_len`].
fn row_at(rows: usize, off: usize) -> (usize, usize) {
    let (mut lo, mut hi) = (0usize, rows);
    // The last row starting at or before `off` (`lo < hi` throughout: no overflow).
    while hi.wrapping_sub(lo) > 1 {
        let mid = lo.wrapping_add(hi.wrapping_sub(lo) / 2);
        if rows_len(mid as u64) <= off {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    (lo, rows_len(lo as u64))
}

/// Fill `out` with the bytes of the CSV of `rows` steps from byte `off` on; `step(i)` is the
/// state and action of row `i` (its `t`). Returns how many bytes were written: `out.len()`,
/// or fewer when the file ends first (0 when `off` is at or past its end).
pub fn read_csv(
    rows: usize,
    step: impl Fn(usize) -> (State, Action),
    off: usize,
    out: &mut [u8],
) -> usize {
    let n = out.len().min(csv_len(rows).saturating_sub(off));
    let Some(out) = out.get_mut(..n) else {
        return 0;
    };
    // What is still to fill, and how many bytes of the next piece to skip.
    let mut rest = out;
    let mut put = |piece: &[u8], skip: usize| {
        let src = piece.get(skip..).unwrap_or(&[]);
        let take = src.len().min(rest.len());
        let (dst, after) = core::mem::take(&mut rest).split_at_mut(take);
        dst.copy_from_slice(src.get(..take).unwrap_or(&[]));
        rest = after;
        rest.is_empty()
    };
    if put(HEADER.as_bytes(), off) {
        return n;
    }
    let body_off = off.saturating_sub(HEADER.len());
    let (mut i, start) = row_at(rows, body_off);
    let mut skip = body_off.saturating_sub(start);
    let mut text = [0u8; MAX_ROW_LEN];
    while i < rows {
        let (state, action) = step(i);
        let m = row(i as u64, state, action, &mut text);
        if put(text.get(..m).unwrap_or(&[]), skip) {
            break;
        }
        skip = 0;
        i = i.saturating_add(1);
    }
    n
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::highway::pair_from_index;
    use std::vec::Vec;

    fn step(i: usize) -> (State, Action) {
        pair_from_index(i.wrapping_mul(7919) % 25_000).unwrap()
    }

    /// The whole text, rendered row by row (the reference the ranges are checked against).
    fn whole(rows: usize) -> Vec<u8> {
        let mut v = HEADER.as_bytes().to_vec();
        let mut r = [0u8; MAX_ROW_LEN];
        for i in 0..rows {
            let (s, a) = step(i);
            let n = row(i as u64, s, a, &mut r);
            v.extend_from_slice(&r[..n]);
        }
        v
    }

    #[test]
    fn lengths_are_those_of_the_rendered_rows() {
        for rows in [0, 1, 9, 10, 11, 99, 100, 101, 1200, 12_345] {
            assert_eq!(csv_len(rows), whole(rows).len(), "{rows} rows");
        }
        assert_eq!(row_len(0), 12);
        assert_eq!(row_len(u32::MAX.into()), MAX_ROW_LEN);
        let (s, a) = step(3);
        assert_eq!(
            row(1, s, a, &mut [0u8; 11]),
            0,
            "too short: nothing written"
        );
    }

    #[test]
    fn any_byte_range_reads_as_the_whole_text() {
        let rows = 1234;
        let text = whole(rows);
        for chunk in [1, 7, 13, 500, 1437] {
            let mut got = Vec::new();
            let mut off = 0;
            loop {
                let mut out = std::vec![0u8; chunk];
                let n = read_csv(rows, step, off, &mut out);
                if n == 0 {
                    break;
                }
                got.extend_from_slice(&out[..n]);
                off += n;
            }
            assert_eq!(got, text, "chunks of {chunk}");
        }
        // Past the end: nothing.
        assert_eq!(read_csv(rows, step, text.len() + 5, &mut [0u8; 8]), 0);
        assert_eq!(read_csv(0, step, 0, &mut [0u8; 64]), HEADER.len());
    }
}
