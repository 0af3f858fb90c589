/*
 * The reference Cortex-M4 image of the A2L file (codegen/a2l.py, sim/verification/a2l_image.py).
 *
 * It holds what a calibration tool reads and writes through the A2L: the calibration blocks
 * pzc_smc_params and pzc_pid_params (defined in pzc_controller.c, in the linker section
 * .pzc_calibration), one SMC state instance, pzc_stage, and the last DAC code, pzc_dac_code.
 * Linked with mps2_an386.ld and pzc_startup_m4.c, built with -g: the A2L's addresses come from
 * its symbol table, and the checker (sim/verification/a2l_check.py) compares them with its DWARF.
 * The two-page scheme (the A2L's CALIBRATION_METHOD "InCircuit2"): the design's blocks in
 * .pzc_calibration are the reference page (flash); pzc_working holds a copy of both, the working
 * page (RAM), at the same offsets from its start. A tool writes the page the state does not read,
 * then the ECU switches with pzc_smc_select(); the state's pointer `next` is the page it reads.
 * main() initialises the state with the default block, steps the controller a few samples, as
 * an ISR would, then fills the working page and switches to it, so that the image links and runs
 * (under qemu-system-arm -M mps2-an386).
 */
#include <stdint.h>

#include "pzc_controller.h"

pzc_smc_state_t pzc_stage;       /* the SMC state the A2L's MEASUREMENTs describe */
volatile uint16_t pzc_dac_code;  /* the last DAC code (a MEASUREMENT, UWORD) */
/* The working page: both blocks, in the order of the reference page (.pzc_calibration). */
struct pzc_working_page {
    pzc_smc_params_t smc;
    pzc_pid_params_t pid;
} pzc_working;
#ifdef PZC_A2L_EPK
const char pzc_epk[] = PZC_A2L_EPK;  /* the design id, where the A2L's ADDR_EPK points (-D by the build) */
#endif

int main(void)
{
    uint32_t k;
    pzc_smc_init(&pzc_stage);  /* binds the default block, pzc_smc_params */
    pzc_working.smc = pzc_smc_params;  /* the working page starts as the reference page */
    pzc_working.pid = pzc_pid_params;
    for (k = 0u; k < 64u; k++) {
        if (k == 32u) {
            pzc_smc_select(&pzc_stage, &pzc_working.smc);  /* the switch, at a step boundary */
        }
        pzc_dac_code = pzc_smc_step(&pzc_stage, (uint16_t)(32768u + 16u * k), (uint16_t)32768u, 0, 0, 0);
    }
    return 0;
}
