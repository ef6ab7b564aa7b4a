//! **Ours**: the multi-rate option, the slow fuzzy estimates in `D` staggered groups (issue 11).
//!
//! The paper evaluates every fuzzy system (63)-(66) and integrates every adaptive law (71) at
//! every control step. With `D = FIS_DIV > 1` the 18 systems are split into `D` groups of about
//! equal cost and step `k` evaluates and adapts only group `j = k mod D`; every other group's
//! estimate is held from its last evaluation (a zero-order hold):
//!
//! ```text
//! F_hat_m(k) = F_hat_m(k_j),  g_hat_m(k) = g_hat_m(k_j),   k_j = the last step of group j <= k
//! theta(k_j + D) = Proj[ theta(k_j) + D dt * theta_dot(k_j) ]        (71), one Euler step of D dt
//! ```
//!
//! so each law still integrates over all of the time it holds its estimate, at a rate `1/(D dt)`.
//! The sliding-mode laws (37)/(70)/(94), the observers (88)-(89), the virtual control (20)-(22),
//! the allocation and the rotor monitor run at every step with the held estimates. `D = 1` is the
//! paper's schedule: every group is due at every step and the law steps by `1 * dt = dt` (the
//! same bits as before the option existed).
//!
//! The scheduling units are the systems that share a firing: channel `m`'s `F_m`, `g_m` pair
//! (six units, 9 rules, one firing), each of the arm's two 81-rule `F_7i` systems (one unit each:
//! in one group they would make it twice the size of any other; the 81-rule firing is computed
//! once for both when both are due, which only happens for `D = 1`) and the arm's four 9-rule
//! `B_ij` systems (one unit, one firing). The groups are made by the longest-processing-time
//! rule over [`UNIT_COST`]: units in decreasing cost, each to the least loaded group (the first
//! of equals), which gives groups within about one channel unit of each other.

/// Scheduling units: channels `0..6` (`phi .. y`), then the arm's `F_71`, `F_72`, then `B`.
pub const UNITS: usize = 9;
/// Unit index of the arm's first 81-rule system `F_71` (`F_72` is the next).
pub const ARM_F: usize = 6;
/// Unit index of the arm's four 9-rule `B_ij` systems.
pub const ARM_B: usize = 8;
/// Largest group count: one unit per group.
pub const MAX_DIV: usize = UNITS;

/// Cost of each unit's evaluation and adaptive law on the Cortex-M4F, hundreds of
/// instructions (the firmware's `m4-profile --window AdaptiveModel::channel` and `::arm` at
/// 68f6f3e: 2 680 per channel pair, 21 400 for the whole arm, of which the 81-rule firing is
/// about 5 000 and each 81-rule reduction about 5 300). Only the ratios matter.
pub const UNIT_COST: [u16; UNITS] = [27, 27, 27, 27, 27, 27, 103, 103, 43];

/// Which group each unit belongs to and which group is due.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Schedule {
    div: u8,
    phase: u8,
    group: [u8; UNITS],
}

impl Schedule {
    /// The schedule of `div` groups (clamped to `1..=MAX_DIV`), group 0 due first.
    pub fn new(div: usize) -> Schedule {
        let div = div.clamp(1, MAX_DIV);
        let mut load = [0u32; MAX_DIV];
        let mut group = [0u8; UNITS];
        let mut placed = [false; UNITS];
        for _ in 0..UNITS {
            // the costliest unit not yet placed (the first of equals) ...
            let mut unit = None;
            for (u, (&c, &p)) in UNIT_COST.iter().zip(&placed).enumerate() {
                if !p && unit.is_none_or(|b: usize| c > UNIT_COST.get(b).copied().unwrap_or(0)) {
                    unit = Some(u);
                }
            }
            let Some(u) = unit else { break };
            // ... to the least loaded group (the first of equals)
            let mut best = 0;
            for (j, &l) in load.iter().enumerate().take(div) {
                if l < load.get(best).copied().unwrap_or(u32::MAX) {
                    best = j;
                }
            }
            let cost = u32::from(UNIT_COST.get(u).copied().unwrap_or(0));
            if let Some(l) = load.get_mut(best) {
                *l += cost;
            }
            if let Some(g) = group.get_mut(u) {
                *g = best as u8;
            }
            if let Some(p) = placed.get_mut(u) {
                *p = true;
            }
        }
        Schedule {
            div: div as u8,
            phase: 0,
            group,
        }
    }

    /// The number of groups `D`.
    pub fn div(&self) -> usize {
        usize::from(self.div)
    }

    /// Whether `unit` is evaluated and adapted at this step.
    pub fn due(&self, unit: usize) -> bool {
        self.group.get(unit) == Some(&self.phase)
    }

    /// The due flags of every unit at this step.
    pub fn due_units(&self) -> [bool; UNITS] {
        core::array::from_fn(|u| self.due(u))
    }

    /// The group of `unit` (for tests and documentation).
    pub fn group_of(&self, unit: usize) -> Option<usize> {
        self.group.get(unit).map(|&g| usize::from(g))
    }

    /// The step of the adaptive laws of a due group, `D dt`.
    pub fn law_dt(&self, dt: f32) -> f32 {
        f32::from(self.div) * dt
    }

    /// The next step's group is due.
    pub fn advance(&mut self) {
        self.phase = if self.phase + 1 >= self.div {
            0
        } else {
            self.phase + 1
        };
    }

    /// Group 0 due next.
    pub fn restart(&mut self) {
        self.phase = 0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_group_is_every_unit_at_every_step() {
        let mut s = Schedule::new(1);
        for _ in 0..3 {
            assert!(s.due_units().iter().all(|&d| d));
            assert_eq!(s.law_dt(0.001), 0.001);
            s.advance();
        }
    }

    /// Every unit is due exactly once in every `D` consecutive steps, and the groups' costs
    /// are within one channel unit (plus the largest unit's excess) of each other.
    #[test]
    fn every_unit_is_due_once_per_period_and_groups_balance() {
        for div in 1..=MAX_DIV {
            let mut s = Schedule::new(div);
            let mut count = [0usize; UNITS];
            let mut loads = [0u32; MAX_DIV];
            for _ in 0..div {
                let due = s.due_units();
                for u in 0..UNITS {
                    count[u] += usize::from(due[u]);
                }
                let j = s.phase as usize;
                loads[j] = (0..UNITS)
                    .filter(|&u| due[u])
                    .map(|u| u32::from(UNIT_COST[u]))
                    .sum();
                s.advance();
            }
            assert_eq!(count, [1; UNITS], "D = {div}");
            let loads = &loads[..div];
            let (lo, hi) = (loads.iter().min().unwrap(), loads.iter().max().unwrap());
            let total: u32 = UNIT_COST.iter().map(|&c| u32::from(c)).sum();
            // the largest group is never above the larger of the largest unit and the mean
            // plus one channel unit (the LPT bound for these costs)
            let bound = u32::from(UNIT_COST[ARM_F]).max(total / div as u32 + 27);
            assert!(*hi <= bound, "D = {div}: {loads:?}");
            assert!(*lo > 0, "D = {div}: an empty group {loads:?}");
            std::println!("D = {div}: group costs {loads:?}");
        }
        // the two 81-rule systems never share a group when there are two or more
        for div in 2..=MAX_DIV {
            let s = Schedule::new(div);
            assert_ne!(s.group_of(ARM_F), s.group_of(ARM_F + 1), "D = {div}");
        }
    }

    #[test]
    fn out_of_range_counts_are_clamped() {
        assert_eq!(Schedule::new(0).div(), 1);
        assert_eq!(Schedule::new(100).div(), MAX_DIV);
    }
}
