# A world whose run never ends: the only location is the centre of the circle the
# robot turns on (turning left 18 degrees a tick at speed 1, it goes round a 20-gon
# of radius 3.2), so it never comes within arrive_within of it, and never gives up.
# benchmarks/bench_trace.py runs it for as many ticks as it is asked.
locations:
  centre: [-3.2, 0]
plan: [centre]
controller: {arrive_within: 1, give_up_after: null}
