# recognizer_node: live GR_DRL goal recognition (docs/ros.md has every parameter: default, range,
# whether it can change live). Defaults live in the code; this file only overrides. `/**` matches
# the node under any name and namespace (robot1/recognizer_node, ...).
# The launch files load this file first, then their arguments (candidate_goals -> goals and
# goal_ids, model, action_source) on top. Candidate goals default to the test map's G1..G5.
/**:
  ros__parameters:
    action_source: cmd_vel   # observed action: cmd_vel, or odom_twist when commands are not visible (read-only)
    # scoring and posterior (live)
    measure: maxutil         # maxutil (the paper), advantage or likelihood
    temperature: 1.0         # Boltzmann temperature, units of the measure (1e-6..1e6)
    forgetting: 0.0          # fraction of the running score forgotten per update, [0, 0.999]; 0 = the paper's sum
    # observation filters: what the observer receives (live)
    observability: 1.0       # fraction of observations delivered, (0, 1]
    filter_mode: sampling    # sampling (spread uniformly) or failure (contiguous outages)
    noise: none              # none, gaussian, laplace or poisson
    snr_db: 50.0             # noise SNR in dB (-50..200)
    filter_seed: 0           # seed of the filters
    publish_markers: true    # RViz markers on goal_estimate/markers
