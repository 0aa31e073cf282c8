/* Value-reference, type, mode and call-sequence checks: see checks.h. */
#include "checks.h"

#include "fmu_table.h"

const char *const nb_phase_name[] = {"the instantiated state", "initialization mode", "step mode",
                                     "the terminated state", "the fatal state"};

static const char *type_name(int fmi, int type)
{
    static const char *const v2[] = {"?", "Real", "Integer", "Boolean", "String"};
    static const char *const v3[] = {"?", "Float64", "Int32", "Boolean", "String"};
    return (fmi == 3 ? v3 : v2)[type];
}

static const char *a_type(int fmi, int type)
{
    static const char *const v2[] = {"?", "a Real", "an Integer", "a Boolean", "a String"};
    static const char *const v3[] = {"?", "a Float64", "an Int32", "a Boolean", "a String"};
    return (fmi == 3 ? v3 : v2)[type];
}

int nb_check_refs(nb_instance *inst, const char *fn, const unsigned vr[], size_t nvr, const void *values, int type,
                  int set)
{
    const nb_backend *be = inst->be;
    if (!vr || !values) {
        nb_layer_report(inst, NB_ERROR, "%s refused: nvr = %zu with a NULL %s array", fn, nvr,
                        !vr ? "value reference" : "value");
        return 0;
    }
    if (set && inst->phase == NB_TERMINATED) {
        nb_layer_report(inst, NB_ERROR, "%s refused: the instance is terminated; nothing may be set (%s first)", fn,
                        inst->fmi == 3 ? "fmi3Reset" : "fmi2Reset");
        return 0;
    }
    for (size_t i = 0; i < nvr; i++) {
        unsigned r = vr[i];
        if (r < be->nvars && be->vars[r].type == type) {
            int kind = be->vars[r].kind;
            int ok = !set || kind == NB_INPUT || (kind == NB_PARAMETER && inst->phase != NB_STEP_MODE);
            if (ok)
                continue;
            nb_layer_report(inst, NB_ERROR, "%s refused: value reference %u (%s variable '%s') may not be set in %s (FMI "
                            "%s: %s); nothing was set", fn, r, type_name(inst->fmi, type), be->vars[r].name,
                            nb_phase_name[inst->phase], inst->fmi == 3 ? "3.0" : "2.0",
                            inst->phase == NB_STEP_MODE ? "after initialization only inputs and tunable parameters"
                                                        : "before and during initialization only inputs and variables "
                                                          "with a start value (initial exact or approx)");
            return 0;
        }
        if (r < be->nvars)
            nb_layer_report(inst, NB_ERROR, "%s refused: value reference %u is the %s variable '%s', not %s variable "
                            "of %s; nothing was %s", fn, r, type_name(inst->fmi, be->vars[r].type), be->vars[r].name,
                            a_type(inst->fmi, type), NB_MODEL_IDENTIFIER, set ? "set" : "read");
        else
            nb_layer_report(inst, NB_ERROR, "%s refused: value reference %u is not %s variable of %s (no variable has "
                            "this value reference); nothing was %s", fn, r, a_type(inst->fmi, type),
                            NB_MODEL_IDENTIFIER, set ? "set" : "read");
        return 0;
    }
    return 1;
}

int nb_require_phase(nb_instance *inst, const char *fn, unsigned allowed, const char *need)
{
    if (allowed & (1u << inst->phase))
        return 1;
    nb_layer_report(inst, NB_ERROR, "%s refused: the instance is in %s; it must be %s", fn,
                    nb_phase_name[inst->phase], need);
    return 0;
}
