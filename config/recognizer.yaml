# recognizer_node: live GR_DRL goal recognition (docs/ros.md has every parameter: default, range,
# whether it can change live). Defaults live in the code; this file only overrides. `/**` matches
# the node under any name and namespace (robot1/recognizer_node, ...).
# The launch files load this file first, then their arguments (candidate_goals -> goals and
# goal_ids, model, action_source, frame_id) on top. Candidate goals default to the test map's G1..G5.
/**:
  ros__parameters:
    action_source: cmd_vel   # observed action: cmd_vel, or odom_twist when commands are not visible (read-only)
    # observation filters: what the observer receives (live). The demo observes everything.
    observability: 1.0       # fraction of observations delivered, (0, 1]
    filter_mode: sampling    # sampling (spread uniformly) or failure (contiguous outages)
    noise: none              # none, gaussian, laplace or poisson
    filter_seed: 0           # seed of the filters
    publish_markers: true    # RViz markers on goal_estimate/markers
    # Scoring and posterior are left to the code's defaults (docs/ros.md); to pin them, e.g.:
    # measure: maxutil       # maxutil (the paper), advantage or likelihood (live)
    # temperature: 10.0      # Boltzmann temperature, units of the measure (live)
    # forgetting: 0.0        # fraction of the running score forgotten per update, [0, 0.999] (live)
    # snr_db: 50.0           # noise SNR in dB (live)
