% A top layer of your own: the seed's ("Code for the top layer") with its own
% plan, and the report the runner reads to know which location was reached
% and when the plan is done.
%
%   situated run --top-rules examples/my_top.pl
%
% The plan is this file's (the assign(to_do, ..., 0) fact below), so
% --plan is refused. at(Loc, Coords) comes from the world's named locations.

:- input arrived/1.
:- external at/2.
:- output goal_pos, reached/2, done/1.

% The seed's two rules: on arrival, the next location's coordinates become
% the goal, and it leaves the list of locations to do.
assign(goal_pos, Coords, T) <-
    arrived(T) ∧
    was(to_do, [goto(Loc)|_R], _T0, T) ∧
    at(Loc, Coords).
assign(to_do, R, T) <-
    arrived(T) ∧
    was(to_do, [_C|R], _T0, T).

% The report: the name of the location being headed for, the location just
% reached, and whether the list of locations to do was already empty.
assign(goal_loc, Loc, T) <- arrived(T) ∧ was(to_do, [goto(Loc)|_R], _T0, T).
reached(Loc, T) <- arrived(T) ∧ was(goal_loc, Loc, _T0, T).
done(T) <- arrived(T) ∧ was(to_do, [], _T0, T).

% The plan, as the seed's "Simulation of the Robot" starts it: assigned at
% time 0, and the layer acts as if it arrived at time 1.
assign(to_do, [goto(storage), goto(o103), goto(mail)], 0).
arrived(1).
