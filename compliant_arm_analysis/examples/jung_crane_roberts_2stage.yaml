# Numerical example of Jung, Crane & Roberts, "Stiffness mapping of planar compliant parallel
# mechanisms in a serial arrangement" (sec 5, Tables 1 and 2), in the paper's units: cm, N, N/cm.
#
# The text says springs 4-6 join body A to ground, but the tables only balance the other way round:
# springs 1-3 join ground to body A (E1->A1, E2->A2, E3->A3) and springs 4-6 join body A to body B
# (A1->B1, A4->B2, A3->B3). With this connectivity body A is in equilibrium and the wrench that holds
# body B is the paper's w_ext = (0.01 N, -0.02 N, 0.03 N cm).
#
#   stack_stiffness jung_crane_roberts_2stage.yaml
# prints K = [[0.0108, -0.0172, -0.0797], [-0.0172, 0.3446, 0.8351], [-0.0997, 0.8251, 2.6567]].
units: "length cm, force N, k N/cm; K in N/cm, N, N cm/rad"
description: "Jung, Crane & Roberts numerical example (body 1 = A, body 2 = B)"
stages:
  - springs:  # stage 1: ground (E) -> body A, springs 1, 2, 3
      - {k: 0.2, free_length: 5.0040, base: [0.0000, 0.0000], moving: [0.9036, 4.5962]}  # E1 -> A1
      - {k: 0.3, free_length: 2.2860, base: [1.5000, 1.2000], moving: [2.5318, 3.4347]}  # E2 -> A2
      - {k: 0.4, free_length: 4.9458, base: [3.0000, 0.5000], moving: [2.7236, 5.4255]}  # E3 -> A3
  - springs:  # stage 2: body A -> body B, springs 4, 5, 6
      - {k: 0.5, free_length: 5.5145, base: [0.9036, 4.5962], moving: [0.0903, 9.8612]}  # A1 -> B1
      - {k: 0.6, free_length: 3.1573, base: [1.6063, 5.4659], moving: [1.7063, 8.6833]}  # A4 -> B2
      - {k: 0.7, free_length: 5.2568, base: [2.7236, 5.4255], moving: [1.9185, 10.6721]}  # A3 -> B3
