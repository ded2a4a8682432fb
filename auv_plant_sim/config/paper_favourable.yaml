# Overlay on config/paper.yaml: the variant of what the paper leaves unsaid that is most
# favourable to its claims (auv_plant_sim.studies.sensitivity, the main job finds it
# again on every run). Only these values differ from paper.yaml.
#   experiment --base paper.yaml --params-file paper_favourable.yaml
/**/depth_controller:
  ros__parameters:
    fuzzy.e_gain: 4.0
    fuzzy.de_gain: 2.0
    fuzzy.u_gain: 12.0
    lead.gain: 4.0
    lead.time_constant: 1.0
    lead.alpha: 0.05
/**/setpoint:
  ros__parameters:
    sine.amplitude: 1.0
    sine.period: 30.0
