/* Compile-time checks of adccap's register layers against ST's own headers (CMSIS device
 * header and LL drivers): every register offset, bit, field and address that both name must
 * be equal. Included only by adccap_cmsis_g4.c / adccap_cmsis_f4.c, which the MicroPython port
 * build compiles (micropython.mk) and `make -C firmware cmsis-check` compiles against a
 * MicroPython tree's stm32lib; they emit no code. */
#ifndef USLOC_ADCCAP_CMSIS_H
#define USLOC_ADCCAP_CMSIS_H

#include <stddef.h>

/* adccap's value `ours` is ST's `st`. */
#define ADCCAP_SAME(ours, st) _Static_assert((ours) == (st), "adccap: " #ours " != " #st)
/* Register `reg` sits at the same offset in adccap's block `ours_t` as in ST's `st_t`. */
#define ADCCAP_AT(ours_t, st_t, reg) \
    _Static_assert(offsetof(ours_t, reg) == offsetof(st_t, reg), \
                   "adccap: " #ours_t "." #reg " is not at " #st_t "." #reg)

/* The timer and GPIO blocks of adccap_regs.h, same on both families. */
#define ADCCAP_CHECK_TIM_GPIO()                                   \
    ADCCAP_AT(adccap_tim_t, TIM_TypeDef, CR1);                    \
    ADCCAP_AT(adccap_tim_t, TIM_TypeDef, CR2);                    \
    ADCCAP_AT(adccap_tim_t, TIM_TypeDef, SMCR);                   \
    ADCCAP_AT(adccap_tim_t, TIM_TypeDef, DIER);                   \
    ADCCAP_AT(adccap_tim_t, TIM_TypeDef, SR);                     \
    ADCCAP_AT(adccap_tim_t, TIM_TypeDef, EGR);                    \
    ADCCAP_AT(adccap_tim_t, TIM_TypeDef, CNT);                    \
    ADCCAP_AT(adccap_tim_t, TIM_TypeDef, PSC);                    \
    ADCCAP_AT(adccap_tim_t, TIM_TypeDef, ARR);                    \
    ADCCAP_SAME(ADCCAP_TIM2_BASE, TIM2_BASE);                     \
    ADCCAP_SAME(ADCCAP_TIM_CR1_CEN, TIM_CR1_CEN);                 \
    ADCCAP_SAME(ADCCAP_TIM_CR1_ARPE, TIM_CR1_ARPE);               \
    ADCCAP_SAME(ADCCAP_TIM_CR2_MMS_UPDATE, LL_TIM_TRGO_UPDATE);   \
    ADCCAP_SAME(ADCCAP_TIM_EGR_UG, TIM_EGR_UG);                   \
    ADCCAP_AT(adccap_gpio_t, GPIO_TypeDef, MODER);                \
    ADCCAP_AT(adccap_gpio_t, GPIO_TypeDef, IDR);                  \
    ADCCAP_AT(adccap_gpio_t, GPIO_TypeDef, ODR);                  \
    ADCCAP_AT(adccap_gpio_t, GPIO_TypeDef, BSRR);                 \
    ADCCAP_SAME(ADCCAP_GPIO_STRIDE, GPIOB_BASE - GPIOA_BASE);     \
    ADCCAP_SAME(ADCCAP_GPIO_MODER_ANALOG, LL_GPIO_MODE_ANALOG)

#endif
