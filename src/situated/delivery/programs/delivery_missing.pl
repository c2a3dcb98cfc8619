% ---------------------------------------------------------------------------
% PREDICATES THE SEED LEAVES OUT.
% Goes with: delivery_middle.pl.
% The seed's middle layer (delivery_middle.pl) calls these without defining
% them. They are written here to behave exactly as situated's Python middle
% layer does, computing the same floating-point numbers in the same order.
% (The top layer's at/2 is the other one the seed leaves out: it is supplied
% in Python from the world's named locations, see delivery_top.pl.)
% ---------------------------------------------------------------------------

:- input compass, goal_pos.
:- external straight_within/1.

% robot_pos(Coords, T): the robot is at Coords = (X, Y) at time T. It is the
% position in the body's percept, sent up as a fact each tick.
:- input robot_pos/2.

% goal_direction(G, T): the goal is in direction G from the robot at time T,
% in degrees anticlockwise from the x axis, in (-180, 180]. (180 / pi) is
% folded into one constant when the program loads, as in Python's degrees().
goal_direction(G, T) <-
    val(goal_pos, (GX, GY), T) ∧
    robot_pos((X, Y), T) ∧
    G is atan2(GY - Y, GX - X) * (180 / pi).

% The goal is straight ahead within straight_within degrees either side (the
% seed's 11), else to the right (goal_is(left, T) is the seed's). With no
% goal yet, go straight.
goal_is(straight, T) <-
    goal_direction(G, T) ∧ val(compass, C, T) ∧ straight_within(W) ∧
    D is (G - C + 540) mod 360 - 180 ∧
    D =< W ∧ D >= -W.
goal_is(right, T) <-
    goal_direction(G, T) ∧ val(compass, C, T) ∧ straight_within(W) ∧
    (G - C + 540) mod 360 - 180 < -W.
goal_is(straight, T) <- ~ val(goal_pos, _, T).
