//! Reinforcement learning of the NN policy on episode length (SPEC 11; the paper's
//! conclusion: "extend this approach with an RL framework to further improve the neural
//! network policy"): the stochastic policy over the network's moves ([`policy`]), its
//! rollouts in lockstep ([`rollout`]), the objective's terms ([`objective`]), the run's
//! configuration ([`config`]) and the run itself ([`run`]).

pub(crate) mod config;
pub(crate) mod objective;
pub(crate) mod policy;
pub(crate) mod rollout;
pub(crate) mod run;
