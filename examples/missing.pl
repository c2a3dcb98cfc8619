% The predicates the seed's middle layer uses but never defines, for
% my_middle.pl (read the two files as one program):
%
%   situated rules check examples/my_middle.pl examples/missing.pl

% robot_pos(Coords, T): the robot is at Coords = (X, Y) at time T; the body
% sends it up as a fact each tick.
:- input robot_pos/2.

% goal_direction(G, T): the goal is in direction G from the robot at time T,
% in degrees anticlockwise from the x axis.
goal_direction(G, T) <-
    val(goal_pos, (GX, GY), T) ∧
    robot_pos((X, Y), T) ∧
    G is atan2(GY - Y, GX - X) * (180 / pi).

% Before the top layer has sent a goal, go straight.
goal_is(straight, T) <- ~ val(goal_pos, _, T).
