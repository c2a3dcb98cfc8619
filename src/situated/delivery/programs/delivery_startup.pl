% The seed's start-up ("Simulation of the Robot"), exactly: the plan is
% assigned at time 0, and the top layer acts as if arrived at time 1.
assign(to_do, [goto(o109), goto(storage), goto(o109), goto(o103)], 0).
arrived(1).
