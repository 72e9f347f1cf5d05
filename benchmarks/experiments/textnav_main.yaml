# Issue 25's TextNav table: 240 TextInstanceNav episodes of the issue-21 houses (the
# realistic detector, 500 steps), every agent, and hsg without the gateway's verify.
#   hsgnav bench make --out runs/bench/data
#   hsgnav eval --config benchmarks/experiments/textnav_main.yaml [--limit 60]
episodes: runs/bench/data/textnav.json.gz
scenes: runs/bench/data/scenes
out: runs/bench/textnav
# hsg and its pair first: a run stopped early (--resume goes on) has what the claims need
runs: [hsg=hsg, hsg-noverify=hsg:instance.verify=false, greedy-semantic=greedy-semantic, fbe=fbe,
       oracle, apexnav=apexnav, vlfm=vlfm]
detector: realistic
max_steps: 500
workers: 2
resume: true
settings:
  sim.width_px: 320
  sim.height_px: 240
