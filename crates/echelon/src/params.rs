//! Algorithm parameters (SPEC 2; Table 1 of the paper and the rest).

/// Which reading of the pull and push functions to use (SPEC 4.3).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PotentialKind {
    /// The well-posed default: `F(x) = x − T`, whose Newton step is `T − x`.
    Newton,
    /// The paper's literal Eqs. 13 and 15, singular at `x₂ = T₂ − 1`.
    Paper,
}

/// How the pull's Newton steps A_ij (Eq. 18) make the pull step (Eq. 17; see the README's
/// departures from SPEC 4).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PullReading {
    /// echelon's default: the mean of the A_ij, saturated once at λ_i (a trust region on the
    /// Newton step of the summed pull).
    Saturated,
    /// SPEC 4.3's first reading: the mean of the A_ij each saturated at λ_i.
    PerTerm,
    /// Eq. 17 as printed: the sum of the unit vectors A_ij / ‖A_ij‖.
    UnitSum,
}

/// Who decides the swarm-wide quantities: the virtual leader, the formation error E and the
/// losses (see the README's "Distributed coordination").
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Coordination {
    /// The paper's reading (SPEC 4.5): one virtual leader, one E(t) = max φ_i and one detection
    /// of losses, computed identically from shared state.
    Centralised,
    /// Every member keeps its own estimate of each, from what its neighbours tell it.
    Distributed,
}

/// Every tunable of a mission. Plain data with public fields; `Default` gives SPEC 2's table.
#[derive(Clone, Debug, PartialEq)]
pub struct Params {
    /// λ, step coefficient and the largest step of a leader per iteration (Eq. 16). Default 0.1.
    pub lambda: f64,
    /// ρ, base of the adaptive step (Eq. 24). Default 0.1.
    pub rho: f64,
    /// C_r, push coefficient (Eq. 20). Default 0.1.
    pub c_r: f64,
    /// μ, push exponent (Eq. 20). Default 1.
    pub mu: f64,
    /// ε_r, formation distance and sensor radius, map units. Default 1.5.
    pub epsilon_r: f64,
    /// The formation-error rule's threshold as a fraction (Eqs. 22–24). Default 0.02.
    pub error_threshold: f64,
    /// Use the adaptive step of Eq. 24 instead of the fixed λ. Default true.
    pub adaptive_step: bool,
    /// Pull/push reading. Default [`PotentialKind::Newton`].
    pub potential: PotentialKind,
    /// How the pull's terms combine (Eq. 17). Default [`PullReading::Saturated`].
    pub pull: PullReading,
    /// The paper's switch (its Section 3.2.2): a neighbour nearer than ε_r is in the obstacle
    /// set only (pushed, not pulled), one at ε_r or more in the target set only. Default false:
    /// every neighbour pulls, and a member nearer than min(d_ij, ε_r) also pushes.
    pub pull_push_switch: bool,
    /// The push acts in 3-D (true, the default) or in x–y only, as the paper's Eq. 14 writes it.
    pub push_3d: bool,
    /// z*, the common flight altitude (Eq. 7), map units. Default 5.
    pub altitude: f64,
    /// Body radius for collision accounting, map units. Default 0.1.
    pub uav_radius: f64,
    /// Links exist between communicating members within this range. Default infinite.
    pub comm_range: f64,
    /// Silent iterations before a neighbour is declared lost. Default 3.
    pub heartbeat_timeout: u64,
    /// Hard stop; reaching it is a failed mission. Default 20000.
    pub max_iterations: u64,
    /// Largest push–pull and altitude-consensus step of a member per iteration. Default 3λ.
    pub max_step: f64,
    /// Members add the leader's step to their own (SPEC 4.3). Default true.
    pub feedforward: bool,
    /// No progress of the leader for this many flight iterations fails the mission. Default 500.
    pub stall_iterations: u64,
    /// Seconds per iteration, for reporting only. Default 0.1.
    pub dt: f64,
    /// Rows E must hold under the threshold for a recovery window to close (at the first of
    /// them). Default 10; 1 closes it at the first row under.
    pub recovery_hold: u64,
    /// Iterations a comm-lost member hovers before it starts to descend (failsafe). Default 20.
    pub failsafe_hold: u64,
    /// Failsafe descent per iteration, map units. Default 0.05.
    pub failsafe_descent: f64,
    /// Resilient mode against Byzantine members: each member checks received
    /// positions against what it senses within ε_r, leaves out the `resilient_f` neighbours
    /// least consistent with the formation, and filters the altitude consensus (W-MSR).
    /// Default false.
    pub resilient: bool,
    /// f, the number of Byzantine members the resilient mode tolerates. Default 1.
    pub resilient_f: u64,
    /// Who decides the virtual leader, E and the losses. Default [`Coordination::Centralised`].
    pub coordination: Coordination,
    /// Distributed mode: how many iterations a member's estimate of E keeps a value it heard,
    /// beyond the link's delay (the max-consensus freshness horizon: at least the
    /// communication graph's diameter). Default 3.
    pub error_horizon: u64,
    /// Distributed mode: iterations from the first notice of a loss to the re-formation every
    /// member takes at once, beyond the link's delay (at least the time the notice takes to
    /// cross the swarm). Default 5.
    pub agreement_window: u64,
}

impl Params {
    /// The lowest a flying member, or the anchor it follows, goes: two body radii above the
    /// ground (z* must be above it). A comm-lost member's failsafe descends to it.
    pub fn flight_floor(&self) -> f64 {
        2.0 * self.uav_radius
    }

    /// λ (the leader's step) or `max_step` (a member's largest), by key, with its value, if it
    /// is beyond the sensing range ε_r: such a step lands where nothing was sensed, and
    /// contacts are counted at rows only (λ = 50 flew a swarm through an obstacle between two
    /// rows). A scenario file refuses it.
    pub fn step_past_sensing(&self) -> Option<(&'static str, f64)> {
        [("lambda", self.lambda), ("max_step", self.max_step)]
            .into_iter()
            .find(|&(_, step)| step > self.epsilon_r)
    }
}

impl Default for Params {
    fn default() -> Self {
        let lambda = 0.1;
        Params {
            lambda,
            rho: 0.1,
            c_r: 0.1,
            mu: 1.0,
            epsilon_r: 1.5,
            error_threshold: 0.02,
            adaptive_step: true,
            potential: PotentialKind::Newton,
            pull: PullReading::Saturated,
            pull_push_switch: false,
            push_3d: true,
            altitude: 5.0,
            uav_radius: 0.1,
            comm_range: f64::INFINITY,
            heartbeat_timeout: 3,
            max_iterations: 20_000,
            max_step: 3.0 * lambda,
            feedforward: true,
            stall_iterations: 500,
            dt: 0.1,
            recovery_hold: 10,
            failsafe_hold: 20,
            failsafe_descent: 0.05,
            resilient: false,
            resilient_f: 1,
            coordination: Coordination::Centralised,
            error_horizon: 3,
            agreement_window: 5,
        }
    }
}
