% A middle layer of your own: the seed's ("Code for the middle layer"), with
% the straight-ahead threshold widened from 11 to 20 degrees. It is read
% together with missing.pl, the predicates the seed leaves out:
%
%   situated rules check examples/my_middle.pl examples/missing.pl
%   situated run --middle-rules examples/my_middle.pl --middle-rules examples/missing.pl
%
% Each tick the body sends up whisker_sensor(on or off, T) and
% robot_pos((X, Y), T) and assigns the compass heading (degrees); the top
% layer assigns goal_pos. This layer sends down steer(D, T) and up arrived(T).

:- input whisker_sensor/2, compass, goal_pos.
:- output steer/2, arrived/1.

% The robot steers towards the goal, except when the whisker sensor is on,
% in which case it turns left.
steer(left, T) <- whisker_sensor(on, T).
steer(D, T) <- whisker_sensor(off, T) ∧ goal_is(D, T).

% goal_is(D, T): the goal is in direction D from the robot. The seed writes
% only the first clause; the other two complete it. The goal counts as
% straight ahead within 20 degrees either side (the seed says 11).
goal_is(left, T) <-
    goal_direction(G, T) ∧ val(compass, C, T) ∧
    (G - C + 540) mod 360 - 180 > 20.
goal_is(straight, T) <-
    goal_direction(G, T) ∧ val(compass, C, T) ∧
    D is (G - C + 540) mod 360 - 180 ∧
    D =< 20 ∧ D >= -20.
goal_is(right, T) <-
    goal_direction(G, T) ∧ val(compass, C, T) ∧
    (G - C + 540) mod 360 - 180 < -20.

% arrived(T): the robot has arrived at, or is close enough to, the
% (previous) goal position.
arrived(T) <-
    was(goal_pos, Goal_Coords, _T0, T) ∧
    robot_pos(Robot_Coords, T) ∧
    close_enough(Goal_Coords, Robot_Coords).

% Here 3.0 is an arbitrarily chosen threshold.
close_enough((X0, Y0), (X1, Y1)) <-
    sqrt((X1 - X0)^2 + (Y1 - Y0)^2) < 3.0.
