# The leaderboard's manifest: the runs that feed it (scripts/reproduce.py runs each as
# `hexatip-evaluate ARGS --out OUT --overwrite` and writes OUT/run.json with the commit) and the tracks
# docs/leaderboard.md shows (hexatip_gym/leaderboard.py renders them; scripts/leaderboard.py writes it).
runs:
  - name: job-dev
    out: docs/job/dev
    args: >-
      --suite hard-job --seed 101 --workers 2 --no-counterfactual
      --policy none,crouch-t0,legs-down-t0,crouch-legs-t0,stop-walking,paper,paper-repeat,paper-posture,paper-guard,oracle-any
  - name: job-test
    out: docs/job/test
    args: >-
      --suite hard-job --workers 2 --no-counterfactual
      --policy none,crouch-t0,legs-down-t0,crouch-legs-t0,stop-walking,paper,paper-repeat,paper-posture,paper-guard,oracle-any
  - name: job-test2
    out: docs/job/test2
    args: >-
      --suite hard-job --seed 2 --workers 2 --no-counterfactual
      --policy none,crouch-t0,legs-down-t0,crouch-legs-t0,stop-walking,paper,paper-repeat,paper-posture,paper-guard,oracle-any
  - name: job-test-detect
    out: docs/job/test-detect
    args: >-
      --suite hard-job --workers 2 --no-counterfactual
      --policy detect:learned+paper,detect:learned+paper-posture
  - name: job-test2-detect
    out: docs/job/test2-detect
    args: >-
      --suite hard-job --seed 2 --workers 2 --no-counterfactual
      --policy detect:learned+paper,detect:learned+paper-posture
  - name: job-test-jobppo
    out: docs/job/test-jobppo
    args: >-
      --suite hard-job --workers 2 --no-counterfactual
      --policy job-ppo:models/job_ppo_s0.zip,job-ppo:models/job_ppo_s1.zip,job-ppo:models/job_ppo_s2.zip
  - name: job-test2-jobppo
    out: docs/job/test2-jobppo
    args: >-
      --suite hard-job --seed 2 --workers 2 --no-counterfactual
      --policy job-ppo:models/job_ppo_s0.zip,job-ppo:models/job_ppo_s1.zip,job-ppo:models/job_ppo_s2.zip
  - name: paper6
    out: docs/paper6
    args: --suite paper6 --workers 2 --policy none,random,table-nearest,paper,oracle
  # the standing tables beside the job (issue #24: re-run once under numerics 2)
  - name: random
    out: docs/standing/random
    args: --suite random --episodes 40 --workers 2 --policy none,paper,paper-repeat,oracle
  - name: walk-flat
    out: docs/standing/walk-flat
    args: --suite walk-flat --workers 2 --policy none,paper
  - name: cliff
    out: docs/standing/cliff
    args: --suite cliff --workers 2 --policy none,paper,oracle
  - name: cliff-paper
    out: docs/standing/cliff-paper
    args: --suite cliff-paper --workers 1 --policy none,paper,oracle
  - name: detect
    out: docs/detection/detect
    args: --detectors all --suite detect --workers 2
  - name: detect-seed1
    out: docs/detection/detect-seed1
    args: --detectors all --suite detect --seed 1 --workers 2
  - name: detect-v2
    out: docs/detection/v2/detect-v2
    args: --detectors all --suite detect-v2 --workers 2
    report: scripts/detection_report.py {out}
  - name: detect-v2-seed1
    out: docs/detection/v2/detect-v2-seed1
    args: --detectors all --suite detect-v2 --seed 1 --workers 2
    report: scripts/detection_report.py {out}
  # the physics checks (a script, not hexatip-evaluate: its printed report is the record)
  - name: physics-roll
    out: docs/physics/roll
    script: benchmarks/check_physics.py --roll --mu 0.8
  - name: physics-residual
    out: docs/physics/residual
    script: benchmarks/check_physics.py --random 4 --seed 123
recovery:
  - title: the robot has a job (hard-job, v4)
    about: >
      56 episodes in 7 families (configs/scenarios/hard-job.yaml): on the deck the robot steps in place
      with the §5.1 tripod gait, walking (cliff) it walks a course. Score per episode = the fraction of
      the job done, counted only when it ends standing where it stood (0 after a fall or a slide); mean
      and IQM over families with stratified-bootstrap 95 % intervals (rliable); rescue / needless / harm
      against `none` on the same episodes; per-family means on the right. Test draws: the suite's seed
      and --seed 2 (the development draw --seed 101 chose every design, docs/job/README.md). Numerics 2
      (docs/numerics.md); the job-ppo models were trained under numerics 1 and are evaluated as shipped;
      the learned detector (v4) was trained under numerics 2 on detect-v2-train (the standing robot) and is
      used as shipped on the stepping robot; detect:learned+paper-posture is paper-posture's rule with it
      as the trigger (job-test-detect, job-test2-detect).
    saturated: []
    policies: [none, crouch-t0, legs-down-t0, crouch-legs-t0, stop-walking, paper, paper-repeat, paper-posture,
               paper-guard, "detect:learned+paper", "detect:learned+paper-posture", "job-ppo:models/job_ppo_s0.zip", "job-ppo:models/job_ppo_s1.zip",
               "job-ppo:models/job_ppo_s2.zip", oracle-any]
    # job-ppo s1: the best of the three seeds on the development draw (docs/ppo/job/dev_scores.md), chosen there
    paired:
      - [paper-guard, paper]
      - [paper, none]
      - [crouch-t0, paper]
      - [legs-down-t0, paper]
      - [crouch-legs-t0, paper]
      - [stop-walking, paper]
      - ["detect:learned+paper", none]
      - ["detect:learned+paper", crouch-t0]
      - ["detect:learned+paper", paper]
      - ["detect:learned+paper-posture", paper-posture]
      - ["detect:learned+paper-posture", none]
      - ["job-ppo:models/job_ppo_s1.zip", paper-guard]
      - ["job-ppo:models/job_ppo_s1.zip", none]
      - [oracle-any, none]
      - [oracle-any, "job-ppo:models/job_ppo_s1.zip"]
    draws:
      - {draw: hard-job, records: [docs/job/test/episodes.jsonl, docs/job/test-detect/episodes.jsonl, docs/job/test-jobppo/episodes.jsonl], command: "hexatip-evaluate --suite hard-job --no-counterfactual --policy ... (scripts/reproduce.py --only job-test)"}
      - {draw: hard-job --seed 2, records: [docs/job/test2/episodes.jsonl, docs/job/test2-detect/episodes.jsonl, docs/job/test2-jobppo/episodes.jsonl], command: "hexatip-evaluate --suite hard-job --seed 2 --no-counterfactual --policy ... (scripts/reproduce.py --only job-test2)"}
detection:
  - title: tip-over detection (detect)
    about: >
      One no-intervention rollout per episode; a detection is timely if it fires at or before t_last on a
      recoverable fall, a false alarm if it fires on an episode that would not fall (docs/detection/track.md).
      Every built-in at its default and at its threshold tuned on detect-v2-train by the learned detector's
      rule (configs/detectors/tuned.yaml); the learned detector (v4, trained on detect-v2-train: another
      label reference and family mix than this suite's) at its own threshold.
    draws:
      - {draw: detect, csv: docs/detection/detect/detection.csv, command: "hexatip-evaluate --detectors all --suite detect (scripts/reproduce.py --only detect)"}
      - {draw: detect --seed 1, csv: docs/detection/detect-seed1/detection.csv, command: "hexatip-evaluate --detectors all --suite detect --seed 1 (scripts/reproduce.py --only detect-seed1)"}
  - title: tip-over detection v2 (detect-v2, two test draws; issue #25)
    about: >
      300 episodes in two families (tipping: tripods across the tipping axis, 30–40° peaks; mixed: detect's
      draw), plates past the friction angle re-drawn, t_last with the better of the paper's leg move and
      paper-posture (configs/scenarios/detect-v2.yaml, fixed on the development draw seed 99176,
      docs/detection/v2/README.md). Every built-in at its default and at the threshold tuned on the two
      detect-v2-train draws by the learned detector's rule (configs/detectors/tuned.yaml); the learned
      detector (v4: trained on those draws' labels, with a time-to-fall head) at its own threshold.
      Per-family rows, FAR at timely ≥ 0.95 and the paired differences: each draw's report.md.
    draws:
      - {draw: detect-v2, csv: docs/detection/v2/detect-v2/detection.csv, command: "hexatip-evaluate --detectors all --suite detect-v2 (scripts/reproduce.py --only detect-v2)"}
      - {draw: detect-v2 --seed 1, csv: docs/detection/v2/detect-v2-seed1/detection.csv, command: "hexatip-evaluate --detectors all --suite detect-v2 --seed 1 (scripts/reproduce.py --only detect-v2-seed1)"}
