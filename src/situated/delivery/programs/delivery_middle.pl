% The seed's middle layer ("Code for the middle layer"), written as the seed writes it.
% Goes with: delivery_missing.pl.
% (That file has the predicates the seed uses but leaves out: goal_direction/2,
% goal_is(straight, T), goal_is(right, T) and robot_pos/2.)
%
% Each tick the layer below sends whisker_sensor(on or off, T) and
% robot_pos((X, Y), T) and assigns the compass heading C (degrees); the layer
% above assigns goal_pos. The layer sends down steer(D, T) and up arrived(T).
%
% The seed's two "arbitrary" thresholds, 11 degrees and 3.0, are the world
% file's controller numbers straight_within and arrive_within (11 and 3.0
% unless the world says otherwise), supplied in Python.

:- input whisker_sensor/2, compass, goal_pos.
:- external straight_within/1, arrive_within/1.
:- output steer/2, arrived/1.

% steer(D, T) means that the robot will steer in direction D at time T,
% where D is one of left, straight and right.
% The robot steers towards the goal, except when the whisker sensor is on,
% in which case it turns left.
steer(left, T) <- whisker_sensor(on, T).
steer(D, T) <- whisker_sensor(off, T) ∧ goal_is(D, T).

% goal_is(D, T) means the goal is in direction D from the robot.
goal_is(left, T) <-
    goal_direction(G, T) ∧ val(compass, C, T) ∧ straight_within(W) ∧
    (G - C + 540) mod 360 - 180 > W.

% arrived(T) is true if the robot has arrived at, or is close enough to,
% the (previous) goal position. (_T0 is the seed's T0; the underscore says
% it is used only once.)
arrived(T) <-
    was(goal_pos, Goal_Coords, _T0, T) ∧
    robot_pos(Robot_Coords, T) ∧
    close_enough(Goal_Coords, Robot_Coords).

% Here 3.0 is an arbitrarily chosen threshold: the world's arrive_within.
close_enough((X0, Y0), (X1, Y1)) <-
    arrive_within(D) ∧ sqrt((X1 - X0)^2 + (Y1 - Y0)^2) < D.
