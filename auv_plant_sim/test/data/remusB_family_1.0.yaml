# identify's fit of a bag of the REMUS 100 variant with a fin that stalls at 0.1745 rad
# (plant_sim: remus.fin.stall_angle 0.174533, remus.fin.post_stall_slope 0,
# remus.trim.buoyancy_offset 2.0 N, remus.trim.pitch_moment 1.0 N m) at 1.0 m/s: the
# first entry of round 3's family (its M_delta_s is the healthy REMUS's within 0.3 %: the
# manoeuvre's fin stayed inside the stall).
family:
- speed: 1.0
  source: remusB_1.0 (a bag of the real nodes in lockstep)
  fin_angle: measured fin angle
  structure: heave_pitch
  model:
    a_q: 2.0019030301373575
    a_theta: -0.6056216359290417
    b_delta: -1.4638697056578225
    a_z: -0.9631766931472712
    inertia: 8.33
  coefficients:
    Z_w:
    - -0.49460576615175084
    - 0.019154817090691605
    - true
    Z_q:
    - 0.38823559078006153
    - 0.0029604543375159483
    - true
    Z_theta:
    - 0.017408255858611044
    - 0.002686179814850204
    - false
    Z_delta_s:
    - -0.12490720931505876
    - 0.0004963600234260709
    - true
    Z_ww:
    - -2.268408253118071
    - 0.14451509884011768
    - true
    Z_qq:
    - 0.6662853891899698
    - 0.055889230710219326
    - true
    c_w:
    - -0.03343872588603356
    - 0.0006981389049220798
    - true
    M_w:
    - 2.9936880616740975
    - 0.0493912553493318
    - true
    M_q:
    - -0.34796090751569986
    - 0.007528752948181581
    - true
    M_theta:
    - -0.7109881546899706
    - 0.0069826858275940824
    - true
    M_delta_s:
    - -0.7078469357397056
    - 0.0012408340940967184
    - true
    M_ww:
    - 1.838084584892299
    - 0.37219632830474036
    - false
    M_qq:
    - -22.87647608739323
    - 0.14448686864202037
    - true
    c_q:
    - 0.1300533990979601
    - 0.0017992500610236417
    - true
  linear:
    states:
    - w
    - q
    - theta
    A:
    - - -0.49460576615175084
      - 0.38823559078006153
      - 0.017408255858611044
    - - 2.9936880616740975
      - -0.34796090751569986
      - -0.7109881546899706
    - - 0.0
      - 1.0
      - 0.0
    B:
    - -0.12490720931505876
    - -0.7078469357397056
    - 0.0
    depth_row:
    - 0.9999798615022079
    - 0.0
    - -0.9983722094024292
  depth_kinematics:
    a_z: -0.9983722094024292
    a_z_ci95: 1.4841258109447077e-05
    a_zw: 0.9999798615022079
    a_zw_ci95: 3.2607963047505256e-05
    residual_std: 7.871652953493848e-06
  vaf_held_out:
    heave_w: 99.99872408432188
    pitch_rate: 99.99917326189204
    pitch: 99.99873431011981
  vaf_fit:
    heave_w: 99.99952226826272
    pitch_rate: 99.99956005422868
    pitch: 99.99943719431008
  noise:
    heave_w: 0.0001284177652996363
    pitch_rate: 0.00041795099804305824
    pitch: 0.0002672214181588274
    depth: 0.019974520504676855
  relative_ci: 0.021636778113765225
  warnings: []
