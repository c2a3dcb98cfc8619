% ---------------------------------------------------------------------------
% SITUATED'S EXTENSION TO THE SEED'S MIDDLE LAYER (not in the seed).
% Giving up on a leg, as situated's Python middle layer does: gave_up(T) holds
% once the goal has stayed the same for give_up_after(N) ticks without the
% robot arriving. give_up_after/1 is supplied in Python from the controller's
% settings (no answer means never give up).
% ---------------------------------------------------------------------------

:- input goal_pos.
:- external give_up_after/1.
:- output gave_up/1.

% A leg starts when the goal from above differs from its previous value.
assign(leg_start, T, T) <- val(goal_pos, G, T) ∧ ~ was(goal_pos, G, _T0, T).

gave_up(T) <- was(leg_start, S, _T0, T) ∧ give_up_after(N) ∧ T - S >= N.
