# walker_rl.replay.FadeSampler: age rank i of N drawn with weight tanh(fade * (i/N)^2).
sampler: fade
fade: 7.0
