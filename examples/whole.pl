% A whole robotic system as rules, of your own: the seed's delivery robot
% (its top and middle layers, and the predicates the seed leaves out)
% together with its environment, the body in the world of world.yaml.
%
%   situated rules simulate examples/whole.pl --from 1 --to 300 --show 'val(robot_pos,(X,Y),T)'
%
% prints the robot's position at each tick. Time runs in ticks from 1, as in
% `situated run`. The body's pose (the fluents robot_pos and compass) at T is
% integrated from the steering chosen at T - 1: turn 18 degrees (or not),
% then move one unit along the new heading. The whisker points 30 degrees right of the heading,
% is 6 units long, and is on when it crosses a wall. Crashes are not modelled.
% Edit the walls, the locations or the plan below and simulate again.

% -- the world: world.yaml's walls (the crate as its four edges) and places ---

wall((40, -10), (40, 20)).
wall((-10, 45), (90, 45)).
wall((60, 5), (66, 5)).
wall((66, 5), (66, 11)).
wall((66, 11), (60, 11)).
wall((60, 11), (60, 5)).

at(dock, (0, 0)).
at(lab, (75, 15)).
at(kitchen, (20, 35)).

% world.yaml's controller numbers: the seed's 11 degrees and 3.0.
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

assign(to_do, [goto(lab), goto(kitchen), goto(dock)], 0).
arrived(1).
