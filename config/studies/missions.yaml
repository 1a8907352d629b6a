# The mission study: how often the RoboSub 2019 mission succeeds, on random courses
# (vortex-world generate, seeds 1-34), under each perception preset (docs/perception.md, "Perception
# presets"), from both coin flips: 34 x 3 x 2 = 204 runs in the in-process mission loop.
# Run: vortex-study missions [--jobs N] (docs/results.md: python -m vortex_sim.results --part
# missions); one run: vortex-study missions --run '17 harsh tails'.
name: missions
description: The RoboSub mission on random courses under perception presets (success rates)
experiments:
  - name: courses
    section: "The mission study"
    scenario: mission_generated
    # a mission that has not ended after 600 s of sim time (twice a clean run's) counts as failed
    defaults: {duration_s: 600.0}
    courses:
      seeds: [1, 34]
      presets: [none, realistic, harsh]
      coin_flips: [heads, tails]
