# identify on a 170 s multisine run of the project REMUS 100 at 1.5 m/s (issue 22)
plant_sim:
  ros__parameters:
    model.source: heave_pitch
    model.heave_pitch.speed: 1.5
    model.heave_pitch.A:
    - -0.7785842458810905
    - 0.5880113498224018
    - 0.020405868547175365
    - 4.428278916483229
    - -0.48028819867222494
    - -0.7017863583736207
    - 0.0
    - 1.0
    - 0.0
    model.heave_pitch.B:
    - -0.282175181082601
    - -1.586990179554608
    - 0.0
    model.heave_pitch.drag:
    - -2.1342806074063683
    - 0.6648545639964681
    - 5.938393915117511
    - -23.135893505734064
    model.heave_pitch.depth_row:
    - 1.0000015025581286
    - -1.4999028359340363
