# results/index.yaml: for every results table of the docs, the page and heading it stands under, the
# records (folders of results/) it is made from and the `marl-land table` call that prints it. The page marks
# each table with `<!-- table: ID -->` on the line before it. tests/runner/test_records.py rebuilds every
# table from its records and fails where the page differs, and fails on a table of docs/experiments* that
# is not indexed here.
#
#   differs: cells of the page that its record does not give, as found: kept, not changed, until the
#     record or the page is settled (the test fails if the page's cells differ otherwise).
#   missing: why a table has no record (it cannot be rebuilt; the test checks its marker only).
tables:
  compare-level2-documented:
    page: docs/experiments/compare-level2.md
    heading: "Rule vs learned: `marl-land compare compare_level2`"
    records: [results/compare_level2_documented_sensors]
    command: marl-land table results/compare_level2_documented_sensors
  compare-level2-ideal:
    page: docs/experiments/compare-level2.md
    heading: "With ideal sensors: the file's default"
    records: [results/compare_level2_ideal_sensors]
    command: marl-land table results/compare_level2_ideal_sensors
  compare-stress:
    page: docs/experiments/compare-stress.md
    heading: "Under stress: `marl-land compare compare_stress`"
    records: [results/compare_stress_rules_vs_learned]
    command: >-
      marl-land table --columns stress results/compare_stress_rules_vs_learned
      --policy level2_tracking --policy level2_paper_rule --policy level2_ppo_watch
      --policy level2_ppo_watch_no_box --policy level2_ppo_decide --policy level2_ppo_decide_no_box
      --policy level2_no_avoidance --policy level2_paper_oracle --policy level2_ppo --policy level2_ppo_no_box
  compare-late:
    page: docs/experiments/compare-late.md
    heading: "Built to break a clock: `marl-land compare compare_late`"
    records: [results/compare_late_watching_not_timing]
    command: marl-land table --columns stress results/compare_late_watching_not_timing
  faults:
    page: docs/experiments/faults.md
    heading: "Faults: `marl-land run faults`"
    records: [results/faults_rules_stay_safe]
    command: marl-land table --columns faults --by cell --across policy results/faults_rules_stay_safe
  faults-published-rule:
    page: docs/experiments/faults.md
    heading: "Faults: `marl-land run faults`"
    records: []
    missing: >-
      the run behind it (marl-land run faults_ablation --out runs/faults_ablation_v1, commit c5daae4) was
      never copied to results/; flying it again and keeping it would let this table be rebuilt
  sensors:
    page: docs/experiments/sensors.md
    heading: "Sensor errors: `marl-land run sensors`"
    records: [results/sensors_ideal_vs_documented]
    command: >-
      marl-land table --columns sensors --by policy,cell results/sensors_ideal_vs_documented
      --policy level2_paper_rule --policy level2_paper_oracle --policy level2_tracking --policy level2_ppo
      --policy level2_no_avoidance
    differs:
      # The tracking rule's mean wait with ideal sensors: its 20 episodes average 9.349 s.
      - {row: 5, column: "L2 waiting (s), mean", page: "9.4", record: "9.3"}
  three-drones:
    page: docs/experiments/three-drones.md
    heading: "N prioritized drones: `marl-land run three_drones`"
    records: [results/three_drones_in_priority_order]
    command: >-
      marl-land table --columns three_drones --by run
      results/three_drones_in_priority_order/tracking_shipped_fresh_seeds
      results/three_drones_in_priority_order/tracking_before_every_site
      results/three_drones_in_priority_order/tracking_before_every_site_fresh_seeds
      results/three_drones_in_priority_order/paper_rule
