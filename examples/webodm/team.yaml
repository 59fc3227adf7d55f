# Team for the WebODM park: two quadrotors and one ground robot (run with ergosar plan-site).
method: multi_optimized
horizon_steps: 200
dt: 1.0
seed: 0
options:
  max_iterations: 60
team:
  - name: uav
    count: 2
    motion: {model: integrator, max_speed: 2.0}
    sensor: {model: gaussian, sigma: 4.0}
  - name: ugv
    count: 1
    motion: {model: diff_drive, max_speed: 1.0, max_curvature: 0.5}
