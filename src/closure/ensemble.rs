//! Several independent closures per material point, averaged: the noise option "K boxes
//! per particle" of the LHMM stress (docs/design.md §6).
//!
//! Every member is advanced under the same gradient over the same interval and the point
//! returns the mean of their stresses, σ̄ = (1/K) Σₖ σₖ. For members that are independent
//! realisations of one micro model — micro boxes of the same melt built with different
//! seeds — σ̄ has the mean of a single member (no bias beyond that of the single box, its
//! finite size included) and 1/K of its variance: the noise of one box of K times the
//! volume at the same cost, without the larger box's memory footprint per member.
//!
//! Seeds: member j of point k of a family seeded `seed` is conventionally built with the
//! seed [`crate::rng::split_seed`]`(split_seed(seed, k), j)`, e.g.
//! `recipe.build(storage, split_seed(seed, k), j)` with a
//! [`crate::closure::MicroDpdRecipe`].

use super::batch::{BatchPoint, ClosureKind};
use super::StressClosure;
use crate::checkpoint::Checkpoint;
use crate::error::Error;
use crate::tensor::{Mat3, SymMat3};

/// K closures of one type advanced together; the point's stress is their mean.
#[derive(Debug, Clone)]
pub struct Ensemble<C, const K: usize> {
    members: [C; K],
}

impl<C: StressClosure, const K: usize> Ensemble<C, K> {
    /// An ensemble of `members` (K ≥ 1), which must all have the same time step
    /// ([`StressClosure::time_quantum`]), else [`Error::InvalidParameter`].
    pub fn new(members: [C; K]) -> Result<Self, Error> {
        if K == 0 {
            return Err(Error::InvalidParameter {
                name: "members",
                reason: "an ensemble needs at least one member",
            });
        }
        let q = members[0].time_quantum().map(f64::to_bits);
        if members
            .iter()
            .any(|m| m.time_quantum().map(f64::to_bits) != q)
        {
            return Err(Error::InvalidParameter {
                name: "members",
                reason: "the members must have the same time step",
            });
        }
        Ok(Ensemble { members })
    }

    /// The members.
    pub fn members(&self) -> &[C; K] {
        &self.members
    }
}

impl<C: StressClosure, const K: usize> StressClosure for Ensemble<C, K> {
    /// Advances every member by `dt` under `l`; returns (1/K) Σₖ σₖ, summed in member
    /// order. On an error of a member, the members before it have advanced.
    fn advance(&mut self, l: &Mat3, dt: f64) -> Result<SymMat3, Error> {
        let mut sum = SymMat3::ZERO;
        for m in self.members.iter_mut() {
            sum += m.advance(l, dt)?;
        }
        Ok(sum * (1.0 / K as f64))
    }

    fn time_quantum(&self) -> Option<f64> {
        self.members.first().and_then(|m| m.time_quantum())
    }
}

/// The state: per member, a length word and its own state.
impl<C: Checkpoint, const K: usize> Checkpoint for Ensemble<C, K> {
    fn state_bytes(&self) -> usize {
        self.members.iter().map(|m| 8 + m.state_bytes()).sum()
    }

    fn save_state(&self, buf: &mut [u8]) -> Result<usize, Error> {
        let needed = self.state_bytes();
        if buf.len() < needed {
            return Err(Error::BufferTooSmall {
                needed,
                given: buf.len(),
            });
        }
        let mut pos = 0;
        for m in &self.members {
            let len = m.state_bytes();
            buf[pos..pos + 8].copy_from_slice(&(len as u64).to_le_bytes());
            pos += 8;
            pos += m.save_state(&mut buf[pos..pos + len])?;
        }
        Ok(pos)
    }

    /// Checks every member's length first; a member's own restore then checks its state
    /// (for members that cannot be tried on a copy, a failing member leaves those before
    /// it restored — the batch checksum of a coupled or batch state guards against
    /// corruption before any restore).
    fn restore_state(&mut self, buf: &[u8]) -> Result<(), Error> {
        let invalid = Error::InvalidState {
            reason: "ensemble state does not fit its members",
        };
        if buf.len() != self.state_bytes() {
            return Err(invalid);
        }
        let mut pos = 0;
        for m in &self.members {
            let mut w = [0u8; 8];
            w.copy_from_slice(&buf[pos..pos + 8]);
            if u64::from_le_bytes(w) != m.state_bytes() as u64 {
                return Err(invalid);
            }
            pos += 8 + m.state_bytes();
        }
        let mut pos = 0;
        for m in self.members.iter_mut() {
            let len = m.state_bytes();
            m.restore_state(&buf[pos + 8..pos + 8 + len])?;
            pos += 8 + len;
        }
        Ok(())
    }
}

/// Saved as a point of its members' kind, with K in the sub-kind word (bits 32 and up).
impl<C: BatchPoint, const K: usize> BatchPoint for Ensemble<C, K> {
    const KIND: ClosureKind = C::KIND;
    fn subkind(&self) -> u64 {
        self.members[0].subkind() | ((K as u64) << 32)
    }
    fn accepts(&self, state: &[u8]) -> bool {
        state.len() == self.state_bytes()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::closure::{Newtonian, SyntheticNoise};
    use crate::rng::split_seed;
    use crate::tensor::mat3_from_rows;

    #[test]
    fn mean_of_members_with_a_k_times_smaller_variance() {
        // K = 4 synthetic-noise members of std s: the ensemble's σ_xy has variance s²/4
        // (independent members); sample variance of n draws has the standard error
        // v √(2/(n−1)) (normal theory).
        let (eta0, s, n) = (2.0, 1.0, 20_000usize);
        let l = mat3_from_rows([[0.0, 0.5, 0.0], [0.0; 3], [0.0; 3]]);
        let members = core::array::from_fn(|j| {
            SyntheticNoise::new(eta0, s, split_seed(split_seed(5, 0), j as u64)).unwrap()
        });
        let mut e: Ensemble<SyntheticNoise, 4> = Ensemble::new(members).unwrap();
        let x: Vec<f64> = (0..n).map(|_| e.advance(&l, 1.0).unwrap().xy).collect();
        let m = x.iter().sum::<f64>() / n as f64;
        let v = x.iter().map(|a| (a - m) * (a - m)).sum::<f64>() / (n as f64 - 1.0);
        let want = s * s / 4.0;
        assert!(
            (m - eta0 * 0.5).abs() < 4.0 * libm::sqrt(want / n as f64),
            "mean {m}"
        );
        assert!(
            (v - want).abs() < 4.0 * want * libm::sqrt(2.0 / (n as f64 - 1.0)),
            "variance {v} vs {want}"
        );
    }

    #[test]
    fn ensemble_of_one_is_its_member_and_state_round_trips() {
        let l = mat3_from_rows([[0.1, 0.5, 0.0], [0.2, -0.1, 0.0], [0.0; 3]]);
        let mut one = Ensemble::new([Newtonian::new(3.0).unwrap()]).unwrap();
        let mut n = Newtonian::new(3.0).unwrap();
        assert_eq!(one.advance(&l, 1.0).unwrap(), n.advance(&l, 1.0).unwrap());
        let mut a = Ensemble::new([
            SyntheticNoise::new(1.0, 0.3, 1).unwrap(),
            SyntheticNoise::new(1.0, 0.3, 2).unwrap(),
        ])
        .unwrap();
        a.advance(&l, 1.0).unwrap();
        let mut buf = vec![0u8; a.state_bytes()];
        a.save_state(&mut buf).unwrap();
        let mut b = Ensemble::new([
            SyntheticNoise::new(1.0, 0.3, 7).unwrap(),
            SyntheticNoise::new(1.0, 0.3, 8).unwrap(),
        ])
        .unwrap();
        assert!(b.restore_state(&buf[..buf.len() - 1]).is_err());
        b.restore_state(&buf).unwrap();
        assert_eq!(a.advance(&l, 1.0).unwrap(), b.advance(&l, 1.0).unwrap());
        assert!(Ensemble::<Newtonian, 0>::new([]).is_err());
    }
}
