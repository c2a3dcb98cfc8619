% A whole robotic system as rules: the delivery robot's controller (the
% seed's top and middle layers, and the predicates the seed leaves out)
% together with its environment (the body and the default world), written
% as the seed writes axioms. On the default world it runs exactly as
% `situated run` does: the same position at every tick, the same arrivals.
%
%   situated rules simulate whole_system.pl --from 1 --to 281 --show 'val(robot_pos, (X, Y), T)'
%
% Time runs in ticks from 1, as in `situated run`. The body's pose is two
% fluents, robot_pos and compass: at each tick the body turns as it was
% steered at the tick before (18 degrees, or not at all), then moves one unit
% along its new heading. The whisker points 30 degrees right of the heading,
% is 6 units long, and is on when it crosses a wall. Crashes and giving up
% are not modelled.

% -- the world: the default world's walls and named locations ----------------

wall((20, 0), (30, 20)).
wall((70, -5), (70, 25)).

at(mail, (-5, 10)).
at(o103, (50, 10)).
at(o109, (100, 10)).
at(storage, (101, 51)).

% The world's controller numbers: the seed's 11 degrees and 3.0.
straight_within(11).
arrive_within(3.0).

% -- the body ------------------------------------------------------------------

% It starts at the world's start pose at the first tick,
assign(robot_pos, (0.0, 0.0), 1).
assign(compass, 90.0, 1).

% and after that turns as it was steered, then moves along its new heading.
assign(compass, C, T) <-
    T0 is T - 1 ∧ steer(D, T0) ∧ turn(D, A) ∧
    val(compass, C0, T0) ∧ C is (C0 + A) mod 360.
assign(robot_pos, (X, Y), T) <-
    T0 is T - 1 ∧ val(robot_pos, (X0, Y0), T0) ∧ val(compass, C, T) ∧
    X is X0 + cos(C * (pi / 180)) ∧
    Y is Y0 + sin(C * (pi / 180)).

turn(left, 18).
turn(straight, 0).
turn(right, -18).

% The body's percepts: where it is, and its whisker.
robot_pos(P, T) <- val(robot_pos, P, T).

whisker_sensor(on, T) <- whisker_hits(T).
whisker_sensor(off, T) <- ~ whisker_hits(T).

whisker_hits(T) <-
    val(robot_pos, (X, Y), T) ∧ val(compass, C, T) ∧
    A is (C - 30) * (pi / 180) ∧
    EX is X + 6 * cos(A) ∧ EY is Y + 6 * sin(A) ∧
    wall(P, Q) ∧ crosses((X, Y), (EX, EY), P, Q).

% crosses(P, Q, R, S): segment PQ crosses segment RS (touching is not modelled).
crosses(P, Q, R, S) <-
    orientation(R, S, P, D1) ∧ orientation(R, S, Q, D2) ∧
    orientation(P, Q, R, D3) ∧ orientation(P, Q, S, D4) ∧
    D1 * D2 < 0 ∧ D3 * D4 < 0.

orientation((AX, AY), (BX, BY), (CX, CY), O) <-
    O is (BX - AX) * (CY - AY) - (BY - AY) * (CX - AX).

% -- the middle layer (the seed's code, and what it leaves out) -----------------

steer(left, T) <- whisker_sensor(on, T).
steer(D, T) <- whisker_sensor(off, T) ∧ goal_is(D, T).

goal_is(left, T) <-
    goal_direction(G, T) ∧ val(compass, C, T) ∧ straight_within(W) ∧
    (G - C + 540) mod 360 - 180 > W.
goal_is(straight, T) <-
    goal_direction(G, T) ∧ val(compass, C, T) ∧ straight_within(W) ∧
    D is (G - C + 540) mod 360 - 180 ∧ D =< W ∧ D >= -W.
goal_is(right, T) <-
    goal_direction(G, T) ∧ val(compass, C, T) ∧ straight_within(W) ∧
    (G - C + 540) mod 360 - 180 < -W.
goal_is(straight, T) <- ~ val(goal_pos, _, T).

goal_direction(G, T) <-
    val(goal_pos, (GX, GY), T) ∧ robot_pos((X, Y), T) ∧
    G is atan2(GY - Y, GX - X) * (180 / pi).

arrived(T) <-
    was(goal_pos, Goal_Coords, _T0, T) ∧
    robot_pos(Robot_Coords, T) ∧
    close_enough(Goal_Coords, Robot_Coords).

close_enough((X0, Y0), (X1, Y1)) <-
    arrive_within(D) ∧ sqrt((X1 - X0)^2 + (Y1 - Y0)^2) < D.

% -- the top layer (the seed's code and start-up) --------------------------------

assign(goal_pos, Coords, T) <-
    arrived(T) ∧
    was(to_do, [goto(Loc)|_R], _T0, T) ∧
    at(Loc, Coords).

assign(to_do, R, T) <-
    arrived(T) ∧
    was(to_do, [_C|R], _T0, T).

assign(to_do, [goto(o109), goto(storage), goto(o109), goto(o103)], 0).
arrived(1).
