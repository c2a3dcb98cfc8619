% The seed's top layer ("Code for the top layer"), written as the seed writes it.
% Its two state variables are fluents: to_do, the list of pending locations,
% and goal_pos, the goal position, which is what it sends down each tick.
% The plan comes from delivery_startup.pl (or from the command line).
%
% at(Loc, Coords) is left out by the seed: it is supplied in Python, from the
% world's named locations. (_R, _T0 and _C are the seed's R, T0 and C; the
% underscore says each is used only once.)

:- input arrived/1.
:- external at/2.
:- output goal_pos.

assign(goal_pos, Coords, T) <-
    arrived(T) ∧
    was(to_do, [goto(Loc)|_R], _T0, T) ∧
    at(Loc, Coords).

assign(to_do, R, T) <-
    arrived(T) ∧
    was(to_do, [_C|R], _T0, T).
